// The formation policy when the server marks a robot leader lost (the scenario's
// `leader_loss`, server/leader_policy.h): the events that record it, the switch of its
// followers to the reference with composed offsets, and the switch back once the leader
// is back and has converged. Part of Hub (hub.h); split from hub.cpp by role.
#include <cmath>
#include <nlohmann/json.hpp>

#include "server/hub.h"
#include "server/leader_policy.h"

namespace testbed::server {

using nlohmann::json;

void Hub::leader_lost(Experiment& e, const std::string& leader) {
  const auto& specs = e.scenario().agents;
  const bool to_reference = e.scenario().leader_loss == scenario::LeaderLossPolicy::kReference;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    if (specs[i].leader != leader) continue;
    ExperimentAgent& a = e.agents()[i];
    // `stop`: nothing to send. No leader data reaches the follower, so its daemon brings
    // it to a controlled stop after stop_timeout and holds it there until data comes back.
    event(&e, a.id, "leader_lost",
          {{"leader", leader}, {"policy", to_reference ? "reference" : "stop"}});
    if (!to_reference || a.on_reference) continue;
    a.on_reference = true;
    reassign(e, i);
  }
}

void Hub::leader_back(const std::string& leader) {
  Experiment* e = running();
  if (!e || !e->agent(leader)) return;
  for (const auto& spec : e->scenario().agents)
    if (spec.leader == leader) event(e, spec.id, "leader_back", {{"leader", leader}});
}

// A follower on the reference goes back to its robot leader once that leader is connected,
// follows its own leader on fresh data and has converged (|e| < kLeaderBackError), so that
// the switch is a small step, not a jump to a robot still catching up.
void Hub::restore_leaders(Experiment& e) {
  const auto& specs = e.scenario().agents;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    ExperimentAgent& a = e.agents()[i];
    if (!a.on_reference || a.switching || specs[i].follows_reference()) continue;
    const auto li = static_cast<std::size_t>(e.scenario().agent_index(specs[i].leader));
    const RobotLink* l = registry_.by_id(e.agents()[li].robot_id);
    if (!l || !l->connected || !l->state) continue;
    const protocol::State& s = *l->state;
    if (s.experiment != static_cast<std::uint32_t>(e.id()) || s.mode != protocol::Mode::kRunning ||
        s.input_seq == 0 || s.input_age > e.scenario().hold_timeout ||
        std::hypot(s.ex, s.ey) >= kLeaderBackError)
      continue;
    a.on_reference = false;
    reassign(e, i);
  }
}

void Hub::reassign(Experiment& e, std::size_t i) {
  ExperimentAgent& a = e.agents()[i];
  if (a.robot_id == 0) return;  // not bound yet: bind_and_assign assigns it as it stands
  if (!a.assigned || a.assign_seq != 0) {
    // Being assigned (a daemon that rejoined): assign it again, as it stands now.
    a.assigned = false, a.assign_seq = 0;
    return;
  }
  a.switching = true;  // both streams until the ACK: the daemon keeps one slot of each
  const int id = e.id();
  const std::string agent_id = a.id;
  send_reliable(a.robot_id, make_assign(e, i), [this, id, agent_id, i](Outcome o) {
    Experiment* ex = find(id);
    if (!ex) return;
    ex->agents()[i].switching = false;
    if (o != Outcome::kOk) {
      event(ex, agent_id, "reroute_failed",
            {{"outcome", o == Outcome::kRefused ? "refused" : "no answer"}});
      return;
    }
    const protocol::Assign m = make_assign(*ex, i);
    event(ex, agent_id, "rerouted",
          {{"follows", m.leader_name.str()},
           {"offset", {m.lx_off, m.ly_off}},
           {"ly_comp", control::to_string(static_cast<control::LyCompMode>(m.ly_comp))}});
  });
}

}  // namespace testbed::server
