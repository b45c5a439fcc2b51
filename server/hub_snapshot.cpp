// The hub's view for the dashboard: the snapshot the WebSocket feed sends at its rate,
// and the STATE arrival times the fan-out telemetry measures against.
#include <cmath>

#include "protocol/clock.h"
#include "server/hub.h"

namespace testbed::server {

using nlohmann::json;
using protocol::monotonic_ns;

namespace {

// A robot in the telemetry snapshot: its link and latest STATE (nulls before the first).
json snapshot_robot(const RobotLink& l) {
  json r = {{"name", l.name}, {"link", l.connected ? "connected" : "lost"},
            {"rtt_ms", l.rtt_ns * 1e-6}, {"loss_percent", l.loss_percent()},
            {"leader", nullptr}, {"leader_point", nullptr}};
  for (const char* k : {"mode", "stop_reason", "t", "x", "y", "theta", "v", "omega", "e", "error",
                        "tau"})
    r[k] = nullptr;
  if (const auto& s = l.state)
    r.update({{"mode", protocol::to_string(s->mode)},
              {"stop_reason", protocol::to_string(s->stop_reason)}, {"t", s->t}, {"x", s->x},
              {"y", s->y}, {"theta", s->theta}, {"v", s->v}, {"omega", s->omega},
              {"e", {s->ex, s->ey}}, {"error", std::hypot(s->ex, s->ey)},
              {"tau", {s->tau_r, s->tau_l}}});
  return r;
}

}  // namespace

json Hub::snapshot() const {
  const Experiment* e = find(active_id_);
  const double t = e ? e->time_at(monotonic_ns()) : 0;
  json robots = json::array();
  for (const RobotLink* l : registry_.all()) {
    json r = snapshot_robot(*l);
    // Its leader in the current experiment, and the point it follows: the reference's
    // pd(t), or the leader robot's latest pose.
    if (const ExperimentAgent* a = e ? e->agent_of_robot(l->id) : nullptr) {
      const auto i = static_cast<std::size_t>(a - e->agents().data());
      const scenario::AgentSpec& spec = e->scenario().agents[i];
      r["leader"] = spec.leader;
      if (spec.follows_reference()) {
        const Eigen::Vector2d p = e->reference().sample(t).p;
        r["leader_point"] = {p.x(), p.y()};
      } else {
        const auto li = static_cast<std::size_t>(e->scenario().agent_index(spec.leader));
        const RobotLink* leader = registry_.by_id(e->agents()[li].robot_id);
        if (leader && leader->state) r["leader_point"] = {leader->state->x, leader->state->y};
      }
    }
    robots.push_back(std::move(r));
  }
  json experiment;
  if (e)
    experiment = {{"id", e->id()}, {"status", to_string(e->status())}, {"t", t},
                  {"duration", e->scenario().duration}};
  // The store's state, small: the dashboard shows a banner while it is not ok.
  json store;
  if (cfg_.store) {
    const db::StoreHealth h = cfg_.store->health();
    store = {{"ok", h.ok}, {"error", h.ok ? json() : json(h.error)}, {"recreated", h.recreated}};
  }
  return {{"type", "snapshot"}, {"t_wall", unix_now()}, {"experiment", experiment},
          {"robots", robots}, {"store", store}};
}

void Hub::state_arrivals(std::vector<std::int64_t>& arrivals_ns) const {
  for (const RobotLink* l : registry_.all())
    if (l->state) arrivals_ns.push_back(l->state_arrival_ns);
}

}  // namespace testbed::server
