#include "server/leader_policy.h"

#include "common/check.h"

namespace testbed::server {

control::FollowerConfig composed_follower(const scenario::Scenario& sc, std::size_t i) {
  const scenario::AgentSpec& me = sc.agents[i];
  control::FollowerConfig f = me.follower;
  double lx = 0, ly = 0;
  // The scenario has no cycles (parse_scenario), so the chain ends at the reference.
  for (const scenario::AgentSpec* a = &me;;) {
    lx += a->follower.gains.L + a->follower.lx_off;
    ly += a->follower.ly_off;
    if (a->follows_reference()) break;
    const int li = sc.agent_index(a->leader);
    TESTBED_CHECK(li >= 0,
                  "composed_follower: a leader that names no agent (parse_scenario checks)");
    a = &sc.agents[static_cast<std::size_t>(li)];
  }
  f.lx_off = lx - f.gains.L;
  f.ly_off = ly;
  if (f.ly_comp == control::LyCompMode::kSmooth && !control::smooth_lambda_valid(f.lx_off)) {
    f.ly_comp = control::LyCompMode::kExact;
    f.ly_derivatives = false;
  }
  return f;
}

}  // namespace testbed::server
