// The formation policy when the core marks a robot leader lost (the scenario's
// `leader_loss`, server/leader_policy.h): the events that record it, the switch of its
// followers to the reference with composed offsets, and the switch back once the leader
// is back and has converged. Part of ExperimentController.
#include <cmath>
#include <nlohmann/json.hpp>

#include "server/experiment_controller.h"
#include "server/leader_policy.h"

namespace testbed::server {

using nlohmann::json;

void ExperimentController::leader_lost(std::int64_t now, Experiment& e, const std::string& leader) {
  const auto& specs = e.scenario().agents;
  const bool to_reference = e.scenario().leader_loss == scenario::LeaderLossPolicy::kReference;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    if (specs[i].leader != leader) continue;
    ExperimentAgent& a = e.agents()[i];
    // `stop`: nothing to send. No leader data reaches the follower, so its daemon brings
    // it to a controlled stop after stop_timeout and holds it there until data comes back.
    event(now, &e, a.id, "leader_lost",
          {{"leader", leader}, {"policy", to_reference ? "reference" : "stop"}});
    if (!to_reference || a.on_reference()) continue;
    a.follow_reference();
    reassign(now, e, i);
  }
}

void ExperimentController::leader_back(std::int64_t now, const std::string& leader) {
  Experiment* e = running();
  if (!e || !e->agent(leader)) return;
  for (const auto& spec : e->scenario().agents)
    if (spec.leader == leader) event(now, e, spec.id, "leader_back", {{"leader", leader}});
}

// A follower on the reference goes back to its robot leader once that leader is connected,
// follows its own leader on fresh data and has converged (|e| < kLeaderBackError), so that
// the switch is a small step, not a jump to a robot still catching up.
void ExperimentController::restore_leaders(std::int64_t now, Experiment& e) {
  for (std::size_t i = 0; i < e.agents().size(); ++i) {
    ExperimentAgent& a = e.agents()[i];
    const std::optional<std::size_t> li = e.leader_index(i);
    if (a.route() != Route::kReference || !li) continue;
    const RobotLink* l = registry_.by_id(e.agents()[*li].robot_id());
    if (!l || !l->connected || !l->state) continue;
    const protocol::State& s = *l->state;
    if (s.experiment != static_cast<std::uint32_t>(e.id()) || s.mode != protocol::Mode::kRunning ||
        s.input_seq == 0 || s.input_age > e.scenario().hold_timeout ||
        std::hypot(s.ex, s.ey) >= kLeaderBackError)
      continue;
    a.follow_leader();
    reassign(now, e, i);
  }
}

// Sends agent i its assignment again as it stands (its leader, or the reference).
void ExperimentController::reassign(std::int64_t now, Experiment& e, std::size_t i) {
  ExperimentAgent& a = e.agents()[i];
  if (a.robot_id() == 0) return;  // not bound yet: bind_and_assign assigns it as it stands
  if (a.assignment() == Assignment::kSending) {
    // Being assigned (a daemon that rejoined): assign it again, as it stands now.
    a.assign_unanswered();
    return;
  }
  if (!a.assigned()) return;  // bound (sent as it stands) or refused
  a.switch_sent();            // both streams until the ACK: the daemon keeps one slot of each
  send_reliable(
      now, a.robot_id(), make_assign(e, i),
      [this, id = e.id(), agent_id = a.id, i](std::int64_t t, Delivery d, protocol::AckStatus) {
        Experiment* ex = find(id);
        if (!ex) return;
        ex->agents()[i].switch_ended();
        if (d != Delivery::kAcked) {
          event(t, ex, agent_id, "reroute_failed",
                {{"outcome", d == Delivery::kRefused ? "refused" : "no answer"}});
          return;
        }
        const protocol::Assign m = make_assign(*ex, i);
        event(t, ex, agent_id, "rerouted",
              {{"follows", m.leader_name.str()},
               {"offset", {m.lx_off, m.ly_off}},
               {"ly_comp", control::to_string(static_cast<control::LyCompMode>(m.ly_comp))}});
      });
}

}  // namespace testbed::server
