// What a follower does when the server marks its robot leader lost (the scenario's
// `leader_loss`; docs/scenarios.md): `stop` — it holds a controlled stop, which its
// daemon's stop_timeout brings about by itself, since no leader data comes; or
// `reference` — it follows the virtual reference directly, with the offsets of its leader
// chain composed, until the leader is back and has converged again.
#pragma once

#include <cstddef>

#include "control/controller.h"
#include "scenario/scenario.h"

namespace testbed::server {

// A robot leader that is back is followed again once its own |e| is below this [m].
inline constexpr double kLeaderBackError = 0.02;

// The follower law of agent `i` following the reference in place of its leader chain
// i → leader → ... → (an agent that follows the reference): the along-track distances add,
// LX = Σ (L + Lxoff) over the chain, so Lxoff = LX − L with the agent's own L; the lateral
// offsets add, Lyoff = Σ Lyoff. The agent's own gains and curvature compensation, except
// that `smooth` becomes `exact` when the composed Lxoff is outside the range its fit is
// valid for (0 < Lxoff < 0.9 m), and L̇Y, L̈Y are then neglected. For an agent that
// follows the reference already, its own law. Precondition: i < sc.agents.size().
control::FollowerConfig composed_follower(const scenario::Scenario& sc, std::size_t i);

}  // namespace testbed::server
