// The core's views: the API's robots and experiments, the snapshot the WebSocket feed
// sends at its rate, and the STATE arrival times the fan-out telemetry measures against.
#include <cmath>

#include "server/experiment_controller.h"

namespace testbed::server {

using nlohmann::json;

namespace {

// A robot in the telemetry snapshot: its link and latest STATE (nulls before the first).
json snapshot_robot(const RobotLink& l) {
  json r = {{"name", l.name},
            {"link", l.connected ? "connected" : "lost"},
            {"rtt_ms", l.rtt_ns * 1e-6},
            {"loss_percent", l.loss_percent()},
            {"leader", nullptr},
            {"leader_point", nullptr}};
  for (const char* k :
       {"mode", "stop_reason", "t", "x", "y", "theta", "v", "omega", "e", "error", "tau"})
    r[k] = nullptr;
  if (const auto& s = l.state)
    r.update({{"mode", protocol::to_string(s->mode)},
              {"stop_reason", protocol::to_string(s->stop_reason)},
              {"t", s->t},
              {"x", s->x},
              {"y", s->y},
              {"theta", s->theta},
              {"v", s->v},
              {"omega", s->omega},
              {"e", {s->ex, s->ey}},
              {"error", std::hypot(s->ex, s->ey)},
              {"tau", {s->tau_r, s->tau_l}}});
  return r;
}

}  // namespace

json ExperimentController::snapshot(std::int64_t now) const {
  const Experiment* e = find(active_id_);
  const double t = e ? e->time_at(now) : 0;
  json robots = json::array();
  for (const RobotLink* l : registry_.all()) {
    json r = snapshot_robot(*l);
    // Its leader in the current experiment, and the point it follows: the reference's
    // pd(t), or the leader robot's latest pose.
    if (const ExperimentAgent* a = e ? e->agent_of_robot(l->id) : nullptr) {
      const auto i = static_cast<std::size_t>(a - e->agents().data());
      const scenario::AgentSpec& spec = e->scenario().agents[i];
      r["leader"] = spec.leader;
      if (const std::optional<std::size_t> li = e->leader_index(i); !li) {
        const Eigen::Vector2d p = e->reference().sample(t).p;
        r["leader_point"] = {p.x(), p.y()};
      } else {
        const RobotLink* leader = registry_.by_id(e->agents()[*li].robot_id());
        if (leader && leader->state) r["leader_point"] = {leader->state->x, leader->state->y};
      }
    }
    robots.push_back(std::move(r));
  }
  json experiment;
  if (e)
    experiment = {{"id", e->id()},
                  {"status", to_string(e->status())},
                  {"t", t},
                  {"duration", e->scenario().duration}};
  // The store's state, small: the dashboard shows a banner while it is not ok.
  json store;
  if (const std::optional<db::StoreHealth> h = recorder_.health())
    store = {
        {"ok", h->ok}, {"error", h->ok ? json() : json(h->error)}, {"recreated", h->recreated}};
  return {{"type", "snapshot"},
          {"t_wall", cfg_.wall_clock()},
          {"experiment", experiment},
          {"robots", robots},
          {"store", store}};
}

void ExperimentController::state_arrivals(std::vector<std::int64_t>& arrivals_ns) const {
  for (const RobotLink* l : registry_.all())
    if (l->state) arrivals_ns.push_back(l->state_arrival_ns);
}

json ExperimentController::robots(std::int64_t now) const {
  json list = json::array();
  for (const RobotLink* l : registry_.all()) list.push_back(to_json(*l, now));
  return list;
}

CommandResult ExperimentController::experiment(std::int64_t now, int id) const {
  const Experiment* e = find(id);
  if (!e)
    return {CommandStatus::kNoSuchExperiment, {{"error", "no experiment " + std::to_string(id)}}};
  json j = e->to_json(now);
  j["store"] = store_json();
  for (auto& a : j["agents"]) {
    const RobotLink* l = registry_.by_id(a["robot_id"].get<std::uint32_t>());
    a["link"] = l ? (l->connected ? "connected" : "lost") : "absent";
    const ExperimentAgent* ea = e->agent_of_robot(a["robot_id"].get<std::uint32_t>());
    a["follows"] = ea && ea->on_reference() ? "reference" : a["leader"];
    if (l && l->state && l->state->experiment == static_cast<std::uint32_t>(id)) {
      a["error"] = std::hypot(l->state->ex, l->state->ey);
      a["mode"] = protocol::to_string(l->state->mode);
    } else {
      a["error"] = nullptr;
      a["mode"] = nullptr;
    }
  }
  return {CommandStatus::kOk, j};
}

json ExperimentController::current_experiment(std::int64_t now) const {
  return find(active_id_) ? experiment(now, active_id_).body : json();
}

json ExperimentController::experiments(std::int64_t now) const {
  json list = json::array();
  for (auto it = experiments_.rbegin(); it != experiments_.rend(); ++it) {
    json j = it->second->to_json(now);
    j.erase("agents");
    j["agents"] = it->second->agents().size();
    list.push_back(j);
  }
  return list;
}

}  // namespace testbed::server
