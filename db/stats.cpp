#include "db/stats.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace testbed::db {
namespace {

using nlohmann::json;

// Why an agent has no error statistics, when none of its samples carries a tracking error.
constexpr const char* kNoSamples = "no samples";
constexpr const char* kNoErrorData =
    "no sample carries a tracking error: the controller never ran on its leader's data "
    "(assigned, waiting, stopped or faulted throughout, or non-finite)";

// A sample carries a tracking error when the law ran on data: the robot was running,
// holding or rejoining and, live, used an input (offline samples have none, and always do); the error
// is finite. Any other sample reports e = 0 or a stale e, which says nothing of settling.
bool carries_error(const SampleRecord& s, bool live, double err) {
  return (s.mode == "running" || s.mode == "holding" || s.mode == "rejoining") && (!live || s.latency) &&
         std::isfinite(err);
}

struct AgentAcc {
  std::size_t samples = 0;     // all of them
  std::vector<double> t, err;  // per sample that carries_error
  double max_tau = 0, time_at_limit = 0;
  std::optional<double> limit;
  std::vector<double> latency;
  std::int64_t overruns = 0;
  double first_t = std::numeric_limits<double>::quiet_NaN();
  double last_t = std::numeric_limits<double>::quiet_NaN();
  bool last_at_limit = false;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto k = static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(p / 100 * v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

json num_or_null(double v) { return std::isfinite(v) ? json(v) : json(); }

json agent_json(const AgentAcc& a, const json& link) {
  double settle = 0;
  for (std::size_t i = 0; i < a.err.size(); ++i)
    if (a.err[i] > kSettledError) settle = a.t[i];
  const bool settled = !a.err.empty() && a.err.back() <= kSettledError;
  double sum2 = 0, mx = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.err.size(); ++i)
    if (a.t[i] > settle) sum2 += a.err[i] * a.err[i], mx = std::max(mx, a.err[i]), ++n;
  const bool none = a.err.empty();
  json j = {{"samples", a.samples},
            {"error_samples", a.err.size()},
            {"settled", none ? json() : json(settled)},
            {"settling_time", settled ? json(settle) : json()},
            {"rms_error_after_settling", settled && n ? json(std::sqrt(sum2 / n)) : json()},
            {"max_error_after_settling", settled && n ? json(mx) : json()},
            {"final_error", a.err.empty() ? json() : json(a.err.back())},
            {"max_torque", a.max_tau},
            {"torque_limit", a.limit ? json(*a.limit) : json()},
            {"time_at_torque_limit", a.time_at_limit},
            {"input_latency_p50", num_or_null(percentile(a.latency, 50))},
            {"input_latency_p99", num_or_null(percentile(a.latency, 99))},
            {"overruns", a.overruns},
            {"packet_loss_percent", link.contains("loss_percent") ? link["loss_percent"] : json()}};
  if (none) j["no_data"] = a.samples == 0 ? kNoSamples : kNoErrorData;
  return j;
}

struct PoseAt {
  double t = std::numeric_limits<double>::quiet_NaN(), x = 0, y = 0;
};

}  // namespace

json experiment_stats(const Store& store, std::int64_t id) {
  const auto exp = store.experiment(id);
  if (!exp) return nullptr;
  std::map<std::string, AgentAcc> acc;
  for (const AgentRecord& a : store.agents(id)) {
    AgentAcc& x = acc[a.agent];
    const json p = json::parse(a.params, nullptr, false);
    if (p.is_object() && p.contains("max_torque") && p["max_torque"].is_number())
      x.limit = p["max_torque"].get<double>();
  }
  // Samples come in (agent, t) order; distances need time order across agents.
  struct P {
    double t, x, y;
    std::size_t agent;
  };
  std::vector<P> poses;
  std::map<std::string, std::size_t> index;
  const bool live = exp->kind == "live";
  SampleCursor c = store.samples(id);
  SampleRecord s;
  while (c.next(s)) {
    AgentAcc& a = acc[s.agent];
    ++a.samples;
    const double err = std::hypot(s.ex, s.ey);
    const double tau = std::max(std::abs(s.tau_r), std::abs(s.tau_l));
    if (std::isfinite(a.last_t) && a.last_at_limit) a.time_at_limit += s.t - a.last_t;
    a.last_at_limit = a.limit && tau >= *a.limit * (1 - 1e-9);
    if (a.samples == 1) a.first_t = s.t;
    a.last_t = s.t;
    if (carries_error(s, live, err)) a.t.push_back(s.t), a.err.push_back(err);
    a.max_tau = std::max(a.max_tau, tau);
    if (s.latency) a.latency.push_back(*s.latency);
    a.overruns = std::max(a.overruns, s.overruns);
    const auto [it, _] = index.try_emplace(s.agent, index.size());
    poses.push_back({s.t, s.true_x.value_or(s.x), s.true_y.value_or(s.y), it->second});
  }
  std::stable_sort(poses.begin(), poses.end(), [](const P& a, const P& b) { return a.t < b.t; });
  // Sample-and-hold: each robot against the latest pose of every other robot, if that
  // pose is no older than the larger of the two robots' sample periods.
  std::vector<PoseAt> latest(index.size());
  std::vector<double> period(index.size(), 0.0);
  for (const auto& [name, i] : index) {
    const AgentAcc& a = acc[name];
    period[i] = a.samples > 1 ? (a.last_t - a.first_t) / static_cast<double>(a.samples - 1) : 0.0;
  }
  double min_dist = std::numeric_limits<double>::infinity();
  std::pair<std::string, std::string> closest;
  std::vector<std::string> names(index.size());
  for (const auto& [name, i] : index) names[i] = name;
  for (const P& p : poses) {
    latest[p.agent] = {p.t, p.x, p.y};
    for (std::size_t j = 0; j < latest.size(); ++j) {
      if (j == p.agent || !std::isfinite(latest[j].t)) continue;
      if (p.t - latest[j].t > std::max(period[j], period[p.agent]) * 1.01 + 1e-9) continue;
      const double d = std::hypot(p.x - latest[j].x, p.y - latest[j].y);
      if (d < min_dist) min_dist = d, closest = {names[p.agent], names[j]};
    }
  }
  std::map<std::string, json> links;
  for (const EventRecord& e : store.events(id))
    if (e.kind == "link" && e.agent) links[*e.agent] = json::parse(e.detail, nullptr, false);
  json agents = json::object();
  for (const auto& [name, a] : acc) agents[name] = agent_json(a, links.count(name) ? links[name] : json::object());
  json out = {{"id", id},
              {"name", exp->name},
              {"kind", exp->kind},
              {"status", exp->status},
              {"agents", agents},
              {"min_distance", std::isfinite(min_dist) ? json(min_dist) : json()},
              {"closest_pair", std::isfinite(min_dist) ? json::array({closest.first, closest.second}) : json()}};
  return out;
}

json compare_stats(const json& a, const json& b) {
  json agents = json::object();
  for (const json* side : {&a, &b})
    for (const auto& [name, _] : (*side)["agents"].items()) agents[name] = json::object();
  for (auto& [name, row] : agents.items()) {
    row["a"] = a["agents"].contains(name) ? a["agents"][name] : json();
    row["b"] = b["agents"].contains(name) ? b["agents"][name] : json();
  }
  return {{"a", {{"id", a["id"]}, {"name", a["name"]}, {"min_distance", a["min_distance"]}}},
          {"b", {{"id", b["id"]}, {"name", b["name"]}, {"min_distance", b["min_distance"]}}},
          {"agents", agents}};
}

}  // namespace testbed::db
