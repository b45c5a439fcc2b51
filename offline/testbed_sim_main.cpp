// testbed-sim: runs a scenario offline and writes samples.csv, summary.json, plot.svg.
#include <sys/statvfs.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>

#include "common/cli.h"
#include "db/store.h"
#include "offline/sim_recorder.h"
#include "scenario/scenario.h"
#include "sim/output_estimate.h"
#include "sim/outputs.h"
#include "sim/simulator.h"
#include "sim/svg_plot.h"

namespace {

constexpr const char* kFooter =
    "Runs SCENARIO offline and writes DIR/samples.csv and DIR/summary.json; --plot also\n"
    "writes DIR/plot.svg; --db also records the run in the experiment store (kind offline),\n"
    "like the server's live runs. --out may be left out with --db.\n"
    "Before running it says how much it will write, and refuses (exit 2, nothing written)\n"
    "past --max-output SIZE (suffixes K, M, G, T, powers of 1000, Ki, Mi, Gi: of 1024) or\n"
    "(exit 1) past the free space of the file system it writes to.\n"
    "Exit codes: 0 ok, 1 run failed (or too little free space), 2 bad input or over\n"
    "--max-output.";

struct Options {
  std::string scenario;
  std::string out;
  std::string db;
  std::uint64_t max_output = testbed::sim::kDefaultMaxOutput;  // [bytes]
  bool plot = false;
  bool quiet = false;
};

void add_options(CLI::App& app, Options& o) {
  namespace cli = testbed::cli;
  cli::setup(app, kFooter);
  app.add_option("scenario", o.scenario, "the scenario file")->type_name("SCENARIO.json");
  app.add_option("--out", o.out, "the folder of samples.csv, summary.json (and plot.svg)")
      ->type_name("DIR");
  app.add_flag("--plot", o.plot, "also writes DIR/plot.svg");
  app.add_option("--db", o.db, "also records the run in the experiment store")->type_name("FILE");
  app.add_option_function<std::string>(
         "--max-output",
         [&o](const std::string& v) {
           const auto size = testbed::sim::parse_size(v);
           if (!size)
             throw cli::UsageError(
                 "--max-output: expected a size such as 500M, 10G or 2000000 (got '" + v + "')");
           o.max_output = *size;
         },
         "refuses a run whose outputs would pass SIZE (default 2G)")
      ->type_name("SIZE");
  app.add_flag("--quiet", o.quiet, "no estimate and no progress on stderr");
}

// The combinations CLI11 does not see.
void check_options(const Options& o) {
  namespace cli = testbed::cli;
  if (o.scenario.empty()) throw cli::UsageError("no scenario given");
  if (o.out.empty() && o.db.empty()) throw cli::UsageError("--out DIR is required (or --db FILE)");
  if (o.out.empty() && o.plot) throw cli::UsageError("--plot needs --out DIR");
}

// On a terminal: a bar, the simulated time and, once a run has gone a second, the wall
// time it still needs at its pace so far.
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled) : on_(enabled) {}
  void update(long done, long total, double t, double duration) {
    if (!on_) return;
    const int width = 30;
    const int filled = static_cast<int>(width * done / total);
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    char eta[48] = "";
    if (elapsed >= 1 && done > 0 && done < total)
      std::snprintf(eta, sizeof eta, "  %.0f s to go   ",
                    elapsed * static_cast<double>(total - done) / static_cast<double>(done));
    std::fprintf(stderr, "\r[%.*s%*s] %3ld%%  t = %.1f / %.1f s%s", filled,
                 "##############################", width - filled, "", 100 * done / total, t,
                 duration, eta);
    if (done == total) std::fputc('\n', stderr);
  }

 private:
  using Clock = std::chrono::steady_clock;
  bool on_;
  Clock::time_point start_ = Clock::now();
};

// The folder `path` is in or will be made in: itself or its nearest existing ancestor.
std::filesystem::path existing_folder(const std::filesystem::path& path) {
  std::error_code ec;
  std::filesystem::path p = std::filesystem::absolute(path, ec);
  while (!p.empty() && !std::filesystem::is_directory(p, ec) && p != p.parent_path())
    p = p.parent_path();
  return p;
}

// What goes where, with the free space there; a folder statvfs cannot read is not checked.
std::vector<testbed::sim::SpaceNeed> space_needs(const Options& o,
                                                 const testbed::sim::OutputEstimate& e) {
  std::vector<testbed::sim::SpaceNeed> needs;
  auto need = [&needs](const std::string& shown, const std::filesystem::path& at,
                       std::uint64_t bytes) {
    struct statvfs fs{};
    if (bytes == 0 || ::statvfs(existing_folder(at).c_str(), &fs) != 0) return;
    needs.push_back({shown, bytes, static_cast<std::uint64_t>(fs.f_fsid),
                     static_cast<std::uint64_t>(fs.f_bavail) * fs.f_frsize});
  };
  if (!o.out.empty()) need("--out " + o.out, o.out, e.dir_bytes());
  if (!o.db.empty() && o.db != ":memory:")
    need("--db " + o.db, std::filesystem::path(o.db).parent_path(), e.store_bytes);
  return needs;
}

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// "agents[0] (a1): final_error" for the first non-finite number of a summary (JSON writes
// them as null), or "" if every one is finite.
std::string first_non_finite(const nlohmann::json& summary) {
  const auto& agents = summary["agents"];
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const std::string where =
        "agents[" + std::to_string(i) + "] (" + agents[i]["id"].get<std::string>() + "): ";
    for (const auto& [key, v] : agents[i].items()) {
      if (v.is_number_float() && !std::isfinite(v.get<double>())) return where + key;
      if (v.is_object())
        for (const auto& [k2, v2] : v.items())
          if (v2.is_number_float() && !std::isfinite(v2.get<double>()))
            return where + key + "." + k2;
    }
  }
  return "";
}

int run(const Options& o) {
  using namespace testbed;
  using namespace testbed::sim;
  const scenario::Scenario sc =
      scenario::load_scenario_file(o.scenario);  // throws scenario::ScenarioError
  // Before anything is written: how much will be, against --max-output and free space.
  const OutputPlan plan{!o.out.empty(), o.plot, !o.db.empty()};
  const OutputEstimate estimate = estimate_outputs(sc, plan);
  if (const auto refusal = over_limit(estimate, plan, o.max_output)) {
    std::fprintf(stderr, "testbed-sim: %s\n", refusal->c_str());
    return 2;
  }
  if (const auto refusal = short_of_space(space_needs(o, estimate))) {
    std::fprintf(stderr, "testbed-sim: %s\n", refusal->c_str());
    return 1;
  }
  if (!o.quiet)
    std::fprintf(stderr, "testbed-sim: writing about %s: %s\n",
                 format_size(estimate.total()).c_str(), describe(estimate, plan).c_str());
  std::optional<std::filesystem::path> dir;
  if (!o.out.empty()) {
    std::filesystem::create_directories(o.out);
    dir = o.out;
  }
  std::unique_ptr<testbed::offline::SimRecorder> recorder;
  if (!o.db.empty())
    recorder = std::make_unique<offline::SimRecorder>(o.db, sc, read_file(o.scenario));

  Simulator sim(sc);
  std::optional<CsvSampleWriter> csv;
  if (dir) csv.emplace((*dir / "samples.csv").string(), sc);
  std::unique_ptr<testbed::control::Trajectory> ref = scenario::make_trajectory(sc.reference);
  PlotCollector plot(sc, *ref);
  ProgressBar bar(!o.quiet && isatty(STDERR_FILENO));
  sim.run(
      [&](const AgentTick& k) {
        if (csv) csv->write(k);
        if (o.plot) plot.add(k);
        if (recorder) recorder->add(k, ref->sample(k.t));
      },
      [&](long done, long total) {
        bar.update(done, total, sim.time() - 1.0 / sc.control_rate, sc.duration);
      });
  if (csv) csv->close();

  const nlohmann::json summary = make_summary(sc, sim.stats());
  // A run that went to inf or NaN has no results: it failed, whatever it wrote so far.
  if (const std::string bad = first_non_finite(summary); !bad.empty())
    throw std::runtime_error(o.scenario + ": " + bad +
                             " is not finite: the run diverged (samples.csv shows where); no "
                             "summary written");
  if (dir) std::ofstream((*dir / "summary.json").string()) << summary.dump(2) << "\n";
  if (dir && o.plot) {
    std::ofstream svg((*dir / "plot.svg").string());
    write_svg_plot(svg, plot.data());
  }
  if (recorder) {
    recorder->finish(summary);
    if (!o.quiet)
      std::fprintf(stderr, "  recorded as experiment %lld in %s\n",
                   static_cast<long long>(recorder->id()), o.db.c_str());
  }
  if (!o.quiet) {
    for (const auto& a : summary["agents"])
      std::fprintf(stderr, "  %-12s final |e| = %.3g m   RMS |e| (2nd half) = %.3g m\n",
                   a["id"].get<std::string>().c_str(), a["final_error"].get<double>(),
                   a["rms_error_second_half"].get<double>());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "testbed-sim: runs a scenario offline and writes samples.csv, summary.json, plot.svg.",
      "testbed-sim"};
  add_options(app, o);
  try {
    app.parse(argc, argv);
    check_options(o);
  } catch (const CLI::Error& e) {
    return testbed::cli::exit(app, e);
  }
  const Options* opts = &o;
  try {
    return run(*opts);
  } catch (const testbed::scenario::ScenarioError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const testbed::db::DbError& e) {
    std::fprintf(stderr, "testbed-sim: --db %s: %s\n", opts->db.c_str(), e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "testbed-sim: %s\n", e.what());
    return 1;
  }
}
