// testbed-sim: runs a scenario offline and writes samples.csv, summary.json, plot.svg.
#include <unistd.h>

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

#include "sim/outputs.h"
#include "db/store.h"
#include "sim/scenario.h"
#include "sim/sim_recorder.h"
#include "sim/simulator.h"
#include "sim/svg_plot.h"

namespace {

constexpr const char* kUsage =
    "usage: testbed-sim SCENARIO.json --out DIR [--plot] [--db FILE] [--quiet]\n"
    "  Runs SCENARIO offline and writes DIR/samples.csv and DIR/summary.json;\n"
    "  --plot also writes DIR/plot.svg; --db also records the run in the experiment store\n"
    "  (kind offline), like the server's live runs. --out may be left out with --db.\n"
    "  Exit codes: 0 ok, 1 run failed, 2 bad input.\n";

struct Options {
  std::string scenario;
  std::string out;
  std::string db;
  bool plot = false;
  bool quiet = false;
};

int usage_error(const std::string& msg) {
  std::fprintf(stderr, "testbed-sim: %s\n%s", msg.c_str(), kUsage);
  return 2;
}

std::optional<Options> parse_args(int argc, char** argv, int& exit_code) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      exit_code = 0;
      return std::nullopt;
    } else if (a == "--out") {
      if (++i >= argc) return exit_code = usage_error("--out needs a directory"), std::nullopt;
      o.out = argv[i];
    } else if (a == "--db") {
      if (++i >= argc) return exit_code = usage_error("--db needs a file"), std::nullopt;
      o.db = argv[i];
    } else if (a == "--plot") {
      o.plot = true;
    } else if (a == "--quiet") {
      o.quiet = true;
    } else if (a.starts_with("-")) {
      return exit_code = usage_error("unknown option '" + a + "'"), std::nullopt;
    } else if (o.scenario.empty()) {
      o.scenario = a;
    } else {
      return exit_code = usage_error("more than one scenario given ('" + a + "')"), std::nullopt;
    }
  }
  if (o.scenario.empty()) return exit_code = usage_error("no scenario given"), std::nullopt;
  if (o.out.empty() && o.db.empty())
    return exit_code = usage_error("--out DIR is required (or --db FILE)"), std::nullopt;
  if (o.out.empty() && o.plot) return exit_code = usage_error("--plot needs --out DIR"), std::nullopt;
  return o;
}

class ProgressBar {
 public:
  explicit ProgressBar(bool enabled) : on_(enabled) {}
  void update(long done, long total, double t, double duration) {
    if (!on_) return;
    const int width = 30;
    const int filled = static_cast<int>(width * done / total);
    std::fprintf(stderr, "\r[%.*s%*s] %3ld%%  t = %.1f / %.1f s", filled,
                 "##############################", width - filled, "", 100 * done / total, t,
                 duration);
    if (done == total) std::fputc('\n', stderr);
  }

 private:
  bool on_;
};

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
  using namespace testbed::sim;
  const Scenario sc = load_scenario_file(o.scenario);  // throws ScenarioError
  std::optional<std::filesystem::path> dir;
  if (!o.out.empty()) {
    std::filesystem::create_directories(o.out);
    dir = o.out;
  }
  std::unique_ptr<SimRecorder> recorder;
  if (!o.db.empty()) recorder = std::make_unique<SimRecorder>(o.db, sc, read_file(o.scenario));

  Simulator sim(sc);
  std::optional<CsvSampleWriter> csv;
  if (dir) csv.emplace((*dir / "samples.csv").string(), sc);
  std::unique_ptr<testbed::control::Trajectory> ref = make_trajectory(sc.reference);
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
  int code = 0;
  const auto opts = parse_args(argc, argv, code);
  if (!opts) return code;
  try {
    return run(*opts);
  } catch (const testbed::sim::ScenarioError& e) {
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
