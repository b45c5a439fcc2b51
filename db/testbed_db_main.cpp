// testbed-db: query the experiment store without the server running.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "common/cli.h"
#include "db/export.h"
#include "db/identify.h"
#include "db/stats.h"
#include "db/store.h"
#include "db/terminal_text.h"
#include "scenario/config_json.h"
#include "scenario/scenario.h"

namespace {

using nlohmann::json;
using namespace testbed::db;

constexpr const char* kFooter =
    "--db FILE and --json may come before or after the command.\n"
    "Exit codes: 0 ok, 1 not found, 2 bad usage, 3 too little excitation to identify.";

using Usage = testbed::cli::UsageError;
struct NotFound : std::runtime_error {
  using std::runtime_error::runtime_error;
};

constexpr int kNotIdentified = 3;  // identify: too little excitation, no estimates

std::int64_t to_id(const std::string& s) {
  std::size_t n = 0;
  long long v = 0;
  try {
    v = std::stoll(s, &n);
  } catch (const std::exception&) {
    n = 0;
  }
  if (n != s.size() || v <= 0) throw Usage("expected an experiment id (a positive whole number), got '" + s + "'");
  return v;
}

double to_number(const std::string& flag, const std::string& s) {
  std::size_t n = 0;
  double v = 0;
  try {
    v = std::stod(s, &n);
  } catch (const std::exception&) {
    n = 0;
  }
  if (n != s.size() || !std::isfinite(v))
    throw Usage(flag + ": expected a number, got '" + s + "'");
  return v;
}

std::string when(double unix_s) {
  if (unix_s <= 0) return "-";
  const auto t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  localtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S", &tm);
  return buf;
}

// JSON output: valid JSON whatever the store holds (control characters come out as \u00XX;
// a byte that is not UTF-8, possible only in a store edited by hand, as U+FFFD).
std::string dump(const json& j, int indent = 2) {
  return j.dump(indent, ' ', false, json::error_handler_t::replace);
}

// A stored JSON column parsed; text that is not JSON (a store edited by hand) as a string,
// never a discarded value (which would print as the invalid "<discarded>").
json stored_json(const std::string& text) {
  json j = json::parse(text, nullptr, false);
  return j.is_discarded() ? json(text) : j;
}

// Stored text on the terminal: control characters escaped (issue 12.15c).
std::string shown(const std::string& s) { return terminal_safe(s); }
std::string shown(const json& s) { return terminal_safe(s.get<std::string>()); }

json to_json(const ExperimentRecord& e) {
  return {{"id", e.id}, {"name", e.name}, {"kind", e.kind}, {"status", e.status},
          {"created", e.created}, {"started", e.started}, {"ended", e.ended},
          {"duration", e.duration}, {"time_scale", e.time_scale}, {"stop_reason", e.stop_reason},
          {"software_version", e.software_version}, {"git_commit", e.git_commit},
          {"notes", e.notes}, {"tags", e.tags}};
}

ExperimentRecord must_get(const Store& s, std::int64_t id) {
  auto e = s.experiment(id);
  if (!e) throw NotFound("no experiment " + std::to_string(id));
  return *e;
}

std::string fmt(const json& v, const char* f = "%.4g") {
  if (v.is_null()) return "-";
  if (v.is_number()) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, v.get<double>());
    return buf;
  }
  if (v.is_boolean()) return v.get<bool>() ? "yes" : "no";
  return v.is_string() ? shown(v) : dump(v, -1);
}

int cmd_list(const Store& s, bool as_json, int limit, int offset) {
  json out = json::array();
  for (const ExperimentRecord& e : s.experiments(limit, offset)) {
    json j = to_json(e);
    j["agents"] = s.agents(e.id).size();
    out.push_back(j);
  }
  if (as_json) return std::cout << dump(out) << "\n", 0;
  std::printf("%5s  %-24s %-8s %-9s %-19s %9s %7s\n", "id", "name", "kind", "status", "started",
              "duration", "agents");
  for (const auto& j : out) {
    // Experiment time covered: the scenario's duration if it ran to the end, else the
    // wall time it ran times its time scale (offline runs always run to the end).
    const bool to_end = j["status"] == "finished";
    const double dur = to_end ? j["duration"].get<double>()
                       : j["ended"].get<double>() > 0 && j["started"].get<double>() > 0
                           ? (j["ended"].get<double>() - j["started"].get<double>()) * j["time_scale"].get<double>()
                           : NAN;
    std::printf("%5lld  %s %-8s %-9s %-19s %8ss %7d\n", j["id"].get<long long>(),
                column(j["name"].get<std::string>(), 24).c_str(), j["kind"].get<std::string>().c_str(),
                j["status"].get<std::string>().c_str(), when(j["started"].get<double>()).c_str(),
                fmt(std::isfinite(dur) ? json(dur) : json(), "%.1f").c_str(), j["agents"].get<int>());
  }
  if (out.empty()) std::printf("(no experiments)\n");
  return 0;
}

int cmd_show(const Store& s, bool as_json, std::int64_t id) {
  const ExperimentRecord e = must_get(s, id);
  json j = to_json(e);
  j["scenario"] = stored_json(e.scenario);
  j["agents"] = json::array();
  for (const AgentRecord& a : s.agents(id))
    j["agents"].push_back({{"agent", a.agent}, {"daemon", a.daemon}, {"plant", a.plant}, {"robot", a.robot},
                           {"leader", a.leader}, {"offset", {a.lx_off, a.ly_off}}, {"ly_comp", a.ly_comp},
                           {"gains", stored_json(a.gains)},
                           {"params", stored_json(a.params)},
                           {"samples", s.count_samples(id, a.agent)}});
  j["events"] = json::array();
  for (const EventRecord& ev : s.events(id))
    j["events"].push_back({{"t", ev.t}, {"agent", ev.agent ? json(*ev.agent) : json()}, {"kind", ev.kind},
                           {"detail", stored_json(ev.detail)}});
  if (as_json) return std::cout << dump(j) << "\n", 0;
  std::printf("experiment %lld: %s (%s, %s%s)\n", static_cast<long long>(id), shown(e.name).c_str(),
              e.kind.c_str(), e.status.c_str(),
              e.stop_reason.empty() ? "" : (", " + shown(e.stop_reason)).c_str());
  std::printf("  created %s  started %s  ended %s  time scale %g\n", when(e.created).c_str(),
              when(e.started).c_str(), when(e.ended).c_str(), e.time_scale);
  std::printf("  software %s (%s)\n", shown(e.software_version).c_str(), shown(e.git_commit).c_str());
  if (!e.tags.empty()) {
    std::printf("  tags:");
    for (const auto& t : e.tags) std::printf(" %s", shown(t).c_str());
    std::printf("\n");
  }
  if (!e.notes.empty()) std::printf("  notes: %s\n", shown(e.notes).c_str());
  std::printf("  %-10s %-10s %-9s %-10s %-8s %-14s %9s\n", "agent", "daemon", "plant", "leader", "ly_comp",
              "offset [m]", "samples");
  for (const auto& a : j["agents"])
    std::printf("  %-10s %-10s %-9s %-10s %-8s %6.3f,%6.3f %9lld\n", shown(a["agent"]).c_str(),
                shown(a["daemon"]).c_str(), shown(a["plant"]).c_str(), shown(a["leader"]).c_str(),
                shown(a["ly_comp"]).c_str(),
                a["offset"][0].get<double>(), a["offset"][1].get<double>(), a["samples"].get<long long>());
  std::printf("  events (%zu):\n", j["events"].size());
  for (const auto& ev : j["events"]) {
    std::string detail = dump(ev["detail"], -1);
    if (detail.size() > 100) detail = detail.substr(0, 97) + "...";
    std::printf("    t=%8.3f  %-8s %-12s %s\n", ev["t"].get<double>(),
                ev["agent"].is_null() ? "" : shown(ev["agent"]).c_str(), shown(ev["kind"]).c_str(),
                detail.c_str());
  }
  return 0;
}

int cmd_export(const Store& s, std::int64_t id, const SampleFilter& f, ExportFormat format,
               const std::string& out_path) {
  must_get(s, id);
  if (f.agent && s.count_samples(id, f.agent) == 0) {
    bool known = false;
    for (const AgentRecord& a : s.agents(id)) known |= a.agent == *f.agent;
    if (!known) throw NotFound("experiment " + std::to_string(id) + " has no agent '" + *f.agent + "'");
  }
  std::ofstream file;
  std::ostream* os = &std::cout;
  if (!out_path.empty()) {
    file.open(out_path, std::ios::binary);
    if (!file) throw std::runtime_error("cannot write " + out_path);
    os = &file;
  }
  SampleExporter ex(s.samples(id, f), format);
  std::string chunk;
  while (ex.next(chunk)) {
    os->write(chunk.data(), static_cast<std::streamsize>(chunk.size()));
    chunk.clear();
  }
  os->flush();
  if (!out_path.empty()) std::fprintf(stderr, "testbed-db: %zu samples to %s\n", ex.rows(), out_path.c_str());
  return 0;
}

void print_stats_rows(const json& agents, const json* other) {
  const char* cols[][2] = {{"settling_time", "settle [s]"}, {"rms_error_after_settling", "RMS |e| [m]"},
                           {"max_error_after_settling", "max |e| [m]"}, {"max_torque", "max |τ| [Nm]"},
                           {"time_at_torque_limit", "at limit [s]"}, {"packet_loss_percent", "loss [%]"},
                           {"input_latency_p50", "lat p50 [s]"}, {"input_latency_p99", "lat p99 [s]"},
                           {"overruns", "overruns"}};
  std::printf("  %-10s", "agent");
  for (const auto& c : cols) std::printf(" %13s", c[1]);
  std::printf("\n");
  for (const auto& [name, a] : agents.items()) {
    const json& row = other ? a["a"] : a;
    std::printf("  %-10s", shown(name).c_str());
    for (const auto& c : cols) std::printf(" %13s", row.is_null() ? "-" : fmt(row[c[0]]).c_str());
    std::printf("\n");
    if (other) {
      const json& r2 = a["b"];
      std::printf("  %-10s", "  vs");
      for (const auto& c : cols) std::printf(" %13s", r2.is_null() ? "-" : fmt(r2[c[0]]).c_str());
      std::printf("\n");
    }
  }
}

int cmd_stats(const Store& s, bool as_json, std::int64_t id) {
  must_get(s, id);
  const json st = experiment_stats(s, id);
  if (as_json) return std::cout << dump(st) << "\n", 0;
  std::printf("experiment %lld: %s (%s)   min distance between robots: %s m %s\n",
              static_cast<long long>(id), shown(st["name"]).c_str(),
              st["status"].get<std::string>().c_str(), fmt(st["min_distance"]).c_str(),
              st["closest_pair"].is_null() ? "" : ("(" + shown(st["closest_pair"][0]) + ", " +
                                                   shown(st["closest_pair"][1]) + ")").c_str());
  print_stats_rows(st["agents"], nullptr);
  for (const auto& [name, a] : st["agents"].items())
    if (a.contains("no_data"))
      std::printf("  %s: no error statistics: %s\n", name.c_str(),
                  a["no_data"].get<std::string>().c_str());
  return 0;
}

int cmd_compare(const Store& s, bool as_json, std::int64_t a, std::int64_t b) {
  must_get(s, a);
  must_get(s, b);
  const json c = compare_stats(experiment_stats(s, a), experiment_stats(s, b));
  if (as_json) return std::cout << dump(c) << "\n", 0;
  std::printf("experiment %lld (%s) vs %lld (%s); min distance %s m vs %s m\n", static_cast<long long>(a),
              shown(c["a"]["name"]).c_str(), static_cast<long long>(b), shown(c["b"]["name"]).c_str(),
              fmt(c["a"]["min_distance"]).c_str(),
              fmt(c["b"]["min_distance"]).c_str());
  print_stats_rows(c["agents"], &c);
  return 0;
}

AgentRecord must_get_agent(const Store& s, std::int64_t id, const std::string& agent) {
  for (const AgentRecord& a : s.agents(id))
    if (a.agent == agent) return a;
  throw NotFound("experiment " + std::to_string(id) + " has no agent '" + agent + "'");
}

// `s` padded with spaces to `width` characters on screen (UTF-8: "m²" is two).
std::string pad(const std::string& s, std::size_t width, bool right = true) {
  std::size_t n = 0;
  for (const char c : s) n += (static_cast<unsigned char>(c) & 0xC0) != 0x80;
  const std::string fill(n < width ? width - n : 0, ' ');
  return right ? fill + s : s + fill;
}

void print_identification(const Identification& id, const ExperimentRecord& e,
                          const std::string& agent) {
  std::printf("experiment %lld (%s), agent %s: %d samples, t = %.3f to %.3f s\n",
              static_cast<long long>(e.id), shown(e.name).c_str(), shown(agent).c_str(), id.samples, id.t0,
              id.t1);
  std::printf("  inputs: %s; %s; windows of %.3g s\n",
              id.input == "torques" ? "u1, u2 from the wheel torques and the stored l, r"
                                    : "u1, u2 as logged",
              id.hold == InputHold::kZeroOrderHold
                  ? "held between samples (zero-order hold)"
                  : "integrated by Simpson's rule (logged slower than controlled)",
              id.window);
  auto row = [](const std::string& label, const std::string& value, const std::string& ci,
                const std::string& stored, const std::string& err) {
    std::printf("  %s %s   %s %s %s\n", pad(label, 16, false).c_str(), pad(value, 10).c_str(),
                pad(ci, 22, false).c_str(), pad(stored, 9).c_str(), pad(err, 10).c_str());
  };
  row("parameter", "estimate", "95 % CI", "stored", "vs stored");
  for (const EquationFit* f : {&id.linear, &id.angular})
    for (const ParameterEstimate* p : {&f->inertia, &f->friction}) {
      const std::string label = p->name + " [" + p->unit + "]";
      const std::string stored = p->stored ? fmt(*p->stored) : "-";
      if (!f->identified) {
        row(label, "-", "(not identified)", stored, "-");
        continue;
      }
      char ci[64], err[32] = "-";
      std::snprintf(ci, sizeof ci, "[%.4g, %.4g]", p->ci_low, p->ci_high);
      if (p->stored && *p->stored != 0)
        std::snprintf(err, sizeof err, "%+.2f %%", 100 * (p->value / *p->stored - 1));
      row(label, fmt(p->value), ci, stored, err);
    }
  auto fit_row = [](const std::string& name, const std::string& windows,
                    const std::string& left_out, const std::string& rms, const std::string& r2,
                    const std::string& cond) {
    std::printf("  %s %s %s %s %s %s\n", pad(name, 10, false).c_str(), pad(windows, 8).c_str(),
                pad(left_out, 9).c_str(), pad(rms, 15).c_str(), pad(r2, 8).c_str(),
                pad(cond, 10).c_str());
  };
  fit_row("equation", "windows", "left out", "residual RMS", "R²", "condition");
  for (const EquationFit* f : {&id.linear, &id.angular}) {
    char rms[32] = "-", r2[16] = "-", cond[16] = "-";
    if (f->identified) {
      std::snprintf(rms, sizeof rms, "%.3g %s", f->residual_rms, f == &id.linear ? "m/s" : "rad/s");
      std::snprintf(r2, sizeof r2, "%.4f", f->r2);
    }
    if (std::isfinite(f->condition)) std::snprintf(cond, sizeof cond, "%.3g", f->condition);
    fit_row(f->name, std::to_string(f->windows), std::to_string(f->unresolved), rms, r2, cond);
  }
}

// The robot file: checked with the simulator's own parser before and after writing.
void write_robot_file(const Identification& id, const AgentRecord& a, const std::string& path) {
  const json robot = identified_robot(id, a.params);
  testbed::scenario::parse_robot_params(robot, path);
  nlohmann::ordered_json file;  // in the order of docs/scenarios.md
  for (const char* key : {"m", "J", "eta", "gamma", "l", "r", "max_torque"})
    if (robot.contains(key)) file[key] = robot[key];
  {
    std::ofstream f(path, std::ios::binary);
    if (!f || !(f << file.dump(2) << "\n")) throw std::runtime_error("cannot write " + path);
  }
  const testbed::control::RobotParams back = testbed::scenario::load_robot_file(path);
  if (back.m != id.linear.inertia.value || back.eta != id.linear.friction.value ||
      back.J != id.angular.inertia.value || back.gamma != id.angular.friction.value)
    throw std::runtime_error(path + ": the robot file does not read back as written");
}

int cmd_identify(const Store& s, bool as_json, std::int64_t id, const std::string& agent,
                 const IdentifyOptions& options, const std::string& out_path) {
  const ExperimentRecord e = must_get(s, id);
  const AgentRecord a = must_get_agent(s, id, agent);
  const Identification r = identify_agent(s, e, a, options);
  if (as_json) {
    json j = testbed::db::to_json(r);
    j["experiment"] = id;
    j["agent"] = a.agent;
    j["robot_file"] = r.ok() && !out_path.empty() ? json(out_path) : json();
    std::cout << dump(j) << "\n";
  } else {
    print_identification(r, e, a.agent);
  }
  if (!r.ok()) {
    std::fprintf(stderr, "testbed-db: %s%s\n", r.message().c_str(),
                 out_path.empty() ? "" : ("; " + out_path + " not written").c_str());
    return kNotIdentified;
  }
  if (!out_path.empty()) {
    write_robot_file(r, a, out_path);
    if (!as_json)
      std::printf("  wrote %s: robot %s with the identified m, eta, J, gamma\n",
                  out_path.c_str(), shown(a.robot).c_str());
  }
  return 0;
}

// The command line, as the commands take it.
struct Args {
  std::string db = "testbed.db", out_path;
  bool as_json = false;
  std::string cmd;
  std::vector<std::string> args;  // the command's positional arguments, as given
  SampleFilter filter;
  ExportFormat format = ExportFormat::kCsv;
  int limit = 50, offset = 0;
  IdentifyOptions ident;
};

void add_commands(CLI::App& app, Args& a) {
  testbed::cli::setup(app, kFooter);
  app.add_option("--db", a.db, "the store")->type_name("FILE")->capture_default_str();
  app.add_flag("--json", a.as_json, "machine-readable output");
  app.require_subcommand(0, 1);  // none: said after parsing
  // A command with positional arguments `names` (each one required).
  auto command = [&](const std::string& name, const std::string& help,
                     std::vector<std::string> names) {
    CLI::App* c = app.add_subcommand(name, help);
    c->fallthrough();  // --db, --json after the command too
    c->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
    c->final_callback([&a, name] { a.cmd = name; });
    a.args.reserve(4);
    for (const std::string& n : names)
      c->add_option_function<std::string>(
           n, [&a](const std::string& v) { a.args.push_back(v); },
           n == "TEXT"  ? "the notes"
           : n == "TAG" ? "the tag"
                        : "an experiment's id")
          ->type_name("")
          ->required();
    return c;
  };
  const auto id_check = testbed::cli::check([](const std::string& v) {
    try {
      to_id(v);
    } catch (const Usage& e) {
      return std::string(e.what());
    }
    return std::string();
  });
  auto bounded = [](const std::string& flag, int& into) {
    return [flag, &into](const std::string& v) {
      try {
        into = static_cast<int>(std::min<std::int64_t>(to_id(v), 1'000'000));
      } catch (const Usage& e) {
        throw Usage(flag + ": " + e.what());
      }
    };
  };
  CLI::App* list = command("list", "experiments, newest first", {});
  list->add_option_function<std::string>("--limit", bounded("--limit", a.limit),
                                         "at most N (default 50)")
      ->type_name("N");
  list->add_option_function<std::string>("--offset", bounded("--offset", a.offset),
                                         "after the N newest")
      ->type_name("N");
  command("show", "one experiment: metadata, agents, events", {"ID"})
      ->get_option("ID")
      ->check(id_check);
  CLI::App* exp =
      command("export", "its samples (CSV columns of testbed-sim's samples.csv)", {"ID"});
  exp->get_option("ID")->check(id_check);
  command("stats", "per-agent error, settling, torque, latency, loss; min distance", {"ID"})
      ->get_option("ID")
      ->check(id_check);
  CLI::App* cmp = command("compare", "two experiments' stats side by side", {"ID1", "ID2"});
  cmp->get_option("ID1")->check(id_check);
  cmp->get_option("ID2")->check(id_check);
  command("note", "set its notes", {"ID", "TEXT"})->get_option("ID")->check(id_check);
  command("tag", "add a tag", {"ID", "TAG"})->get_option("ID")->check(id_check);
  CLI::App* idf = command("identify",
                          "fit m, eta, J, gamma to its torques, v and omega; --out writes a robot "
                          "parameter file",
                          {"ID"});
  idf->get_option("ID")->check(id_check);
  for (CLI::App* c : {exp, idf}) {
    c->add_option_function<std::string>(
         "--agent", [&a](const std::string& v) { a.filter.agent = v; },
         c == exp ? "only this agent's samples" : "the agent to fit (required)")
        ->type_name("A");
    c->add_option("--out", a.out_path,
                  c == exp ? "into FILE (default stdout)" : "writes a robot parameter file")
        ->type_name(c == exp ? "FILE" : "ROBOT.json");
  }
  exp->add_option_function<std::string>(
         "--format",
         [&a](const std::string& f) {
           if (!parse_export_format(f, a.format))
             throw Usage("--format: expected csv or json, got '" + f + "'");
         },
         "csv (default) or json")
      ->type_name("csv|json");
  idf->add_option_function<std::string>(
         "--from", [&a](const std::string& v) { a.ident.from = to_number("--from", v); },
         "from this time of the run [s]")
      ->type_name("T0");
  idf->add_option_function<std::string>(
         "--to", [&a](const std::string& v) { a.ident.to = to_number("--to", v); },
         "up to this time of the run [s]")
      ->type_name("T1");
  idf->add_option_function<std::string>(
         "--window",
         [&a](const std::string& v) {
           a.ident.window = to_number("--window", v);
           if (a.ident.window <= 0) throw Usage("--window: must be > 0 s");
         },
         "the length of one integration window [s] (default 0.2)")
      ->type_name("S");
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  CLI::App app{"testbed-db: query the experiment store without the server running.", "testbed-db"};
  add_commands(app, a);
  app.allow_extras();  // said below: an unknown command by its name
  try {
    app.parse(argc, argv);
    if (const std::vector<std::string> rest = app.remaining(); !rest.empty()) {
      if (a.cmd.empty() && !rest[0].starts_with("-"))
        throw Usage("unknown command '" + rest[0] + "'");
      throw Usage("The following argument was not expected: " + rest[0]);
    }
    if (a.cmd.empty()) throw Usage("no command given");
    if (a.cmd == "identify") {
      if (!a.filter.agent) throw Usage("identify: --agent A is required");
      if (a.ident.from && a.ident.to && *a.ident.from > *a.ident.to)
        throw Usage("identify: --from is after --to");
    }
  } catch (const CLI::Error& e) {
    return testbed::cli::exit(app, e);
  }
  const std::string& db = a.db;
  const std::string& cmd = a.cmd;
  const bool as_json = a.as_json;
  const std::vector<std::string> args = [&] {
    std::vector<std::string> v{a.cmd};
    v.insert(v.end(), a.args.begin(), a.args.end());
    return v;
  }();
  try {
    if (!std::filesystem::exists(db))
      throw NotFound("no store at " + db + " (testbed-server --db or testbed-sim --db create one)");
    const bool writes = cmd == "note" || cmd == "tag";
    Store s = Store::open(db, writes ? Store::Mode::kReadWrite : Store::Mode::kReadOnly);
    if (cmd == "list") return cmd_list(s, as_json, a.limit, a.offset);
    if (cmd == "show") return cmd_show(s, as_json, to_id(args[1]));
    if (cmd == "export") return cmd_export(s, to_id(args[1]), a.filter, a.format, a.out_path);
    if (cmd == "stats") return cmd_stats(s, as_json, to_id(args[1]));
    if (cmd == "compare") return cmd_compare(s, as_json, to_id(args[1]), to_id(args[2]));
    if (cmd == "identify")
      return cmd_identify(s, as_json, to_id(args[1]), *a.filter.agent, a.ident, a.out_path);
    if (cmd == "note") {
      if (!s.set_notes(to_id(args[1]), args[2])) throw NotFound("no experiment " + args[1]);
      return 0;
    }
    if (!s.add_tag(to_id(args[1]), args[2])) throw NotFound("no experiment " + args[1]);
    return 0;
  } catch (const NotFound& e) {
    std::fprintf(stderr, "testbed-db: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "testbed-db: %s\n", e.what());
    return 1;
  }
}
