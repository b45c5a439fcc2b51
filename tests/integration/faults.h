// Shared by the fault tests (issue 6: netem_test.cpp, crash_test.cpp): testbed-netem in
// front of a testbed's server, the paper's circle pentagon at a 100 Hz control rate, and
// figures from the store's samples and events.
#pragma once

#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <vector>

#include "tests/integration/harness.h"

namespace testbed::it {

using nlohmann::json;

inline const std::vector<std::string> kPentagon = {"a1", "a2", "a3", "a4"};
inline constexpr double kStopTimeout = 1.0;  // the scenario default [s of experiment time]

// The circle pentagon at 100 Hz (time scale 10 is then a 1 kHz loop per daemon); the
// `odometry` variant runs each controller on encoder odometry (2048 ticks a turn, an
// absolute fix every second), which gives |e| a floor of about 0.5 mm, as real robots.
inline json pentagon(double duration, bool odometry = false) {
  json j = load_json(source(odometry ? "scenarios/circle_pentagon_odometry.json"
                                     : "scenarios/circle_pentagon.json"));
  j["control_rate"] = 100;
  j["log_rate"] = 50;
  j["duration"] = duration;
  return j;
}

// testbed-netem between the daemons and tb's server; daemons go to port().
class Netem {
 public:
  Netem(Testbed& tb, const std::vector<std::string>& args, const std::string& tag = "netem") {
    std::vector<std::string> argv = {bin("testbed-netem"), "--listen", "127.0.0.1:0", "--server",
                                     "127.0.0.1:" + std::to_string(tb.udp_port())};
    argv.insert(argv.end(), args.begin(), args.end());
    proc_ = std::make_unique<Process>(argv, tb.dir(), tag);
    const std::smatch m =
        proc_->wait_for_output(std::regex(R"(testbed-netem: 127\.0\.0\.1:(\d+) -> )"));
    port_ = static_cast<unsigned short>(std::stoi(m[1]));
  }
  unsigned short port() const { return port_; }
  Process& process() { return *proc_; }
  // Its statistics now (SIGUSR2), as the JSON line it prints.
  json stats() {
    const std::size_t before = count("testbed-netem: stats ");
    proc_->signal(SIGUSR2);
    eventually([&] { return count("testbed-netem: stats ") > before; }, std::chrono::seconds(5));
    const std::string out = proc_->out();
    const auto at = out.rfind("testbed-netem: stats ");
    if (at == std::string::npos) return nullptr;
    return json::parse(out.substr(at + 21, out.find('\n', at) - at - 21), nullptr, false);
  }

 private:
  std::size_t count(const std::string& what) const {
    const std::string out = proc_->out();
    std::size_t n = 0;
    for (auto at = out.find(what); at != std::string::npos; at = out.find(what, at + 1)) ++n;
    return n;
  }
  std::unique_ptr<Process> proc_;
  unsigned short port_ = 0;
};

struct Sample {
  double t, x, y, v, omega, e;
  std::string mode;
};

// An agent's samples from the store, t in [from, to].
inline std::vector<Sample> samples(Testbed& tb, int experiment, const std::string& agent,
                                   double from = 0, double to = 1e9) {
  char q[160];
  std::snprintf(q, sizeof q, "/api/experiments/%d/samples?agent=%s&format=json&from=%.6f&to=%.6f",
                experiment, agent.c_str(), from, to);
  const HttpResult r = tb.get(q);
  std::vector<Sample> out;
  if (r.status != 200 || !r.body.is_array()) return out;
  for (const auto& s : r.body)
    out.push_back({s["t"], s["x"], s["y"], s["v"], s["omega"],
                   std::hypot(s["ex"].get<double>(), s["ey"].get<double>()), s["mode"]});
  return out;
}

inline double rms_error(const std::vector<Sample>& s) {
  double sum = 0;
  for (const auto& x : s) sum += x.e * x.e;
  return s.empty() ? NAN : std::sqrt(sum / static_cast<double>(s.size()));
}
inline double max_error(const std::vector<Sample>& s) {
  double m = 0;
  for (const auto& x : s) m = std::max(m, std::isfinite(x.e) ? x.e : INFINITY);
  return m;
}

inline bool at_rest(const json& robot) {
  const json& s = robot["state"];
  return !s.is_null() && std::abs(s["v"].get<double>()) < 0.01 &&
         std::abs(s["omega"].get<double>()) < 0.01;
}
inline bool at_rest(const Sample& s) { return std::abs(s.v) < 0.01 && std::abs(s.omega) < 0.01; }

inline json events(Testbed& tb, int experiment) {
  return tb.get("/api/experiments/" + std::to_string(experiment) + "/events").body;
}
// The kinds (and for "mode" the mode) of one agent's events from time t on, in order.
inline std::vector<std::string> agent_events(const json& evs, const std::string& agent,
                                             double from = 0) {
  std::vector<std::string> out;
  for (const auto& e : evs) {
    if (e["agent"] != agent || e["t"].get<double>() < from) continue;
    std::string k = e["kind"];
    if (k == "mode") k += " " + e["detail"]["mode"].get<std::string>();
    out.push_back(k);
  }
  return out;
}
inline bool has(const std::vector<std::string>& v, const std::string& what) {
  return std::find(v.begin(), v.end(), what) != v.end();
}
inline std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

// Experiment time of experiment 1 now (from the server).
inline double experiment_t(Testbed& tb, int experiment = 1) {
  return tb.get("/api/experiments/" + std::to_string(experiment)).body["t"].get<double>();
}

// Waits until every agent of the experiment has |e| below `bound` in its latest state.
inline bool converged(Testbed& tb, double bound, int experiment = 1) {
  const json e = tb.get("/api/experiments/" + std::to_string(experiment)).body;
  if (e["status"] != "running") return false;
  for (const auto& a : e["agents"])
    if (a["error"].is_null() || a["error"].get<double>() >= bound || a["mode"] != "running")
      return false;
  return true;
}

// The experiment time at which every agent first has |e| < `bound` (polled), or -1 if
// not within `timeout`.
inline double converged_at(Testbed& tb, double bound, std::chrono::milliseconds timeout) {
  double t = -1;
  eventually(
      [&] {
        if (!converged(tb, bound)) return false;
        t = experiment_t(tb);
        return true;
      },
      timeout, std::chrono::milliseconds(10));
  return t;
}

}  // namespace testbed::it
