// The leader chain as a scenario file's JSON, written once for the tests that run it:
// tests/robot_client/leader_chain_harness.h (offline and live without processes) and
// tests/integration/leader_chain_test.cpp (testbed-server and testbed-robot --fleet); the
// scenario of bench/chain.sh. JSON only, so that either side links what it needs.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace testbed::robot::test {

// "a<i>", built without operator+ (g++ 12's -Wrestrict false positive on "a" + std::string).
inline std::string agent_name(int i) {
  std::string s = "a";
  s += std::to_string(i);
  return s;
}

// A chain of n agents on a line reference (0.5 m/s along x from the origin): a1 follows the
// reference, a(i) follows a(i-1) at offset (0.5, 0), all with agent 1's plant and the paper's
// gains. Agent i starts at rest at (−0.6 i, ±0.2, 0°), so every link has an error to take out.
inline nlohmann::json chain_scenario_json(int n, int control_rate, int log_rate, double duration) {
  nlohmann::json agents = nlohmann::json::array();
  for (int i = 1; i <= n; ++i)
    agents.push_back({{"id", agent_name(i)},
                      {"robot", "agent1"},
                      {"leader", i == 1 ? std::string("reference") : agent_name(i - 1)},
                      {"start", {-0.6 * i, i % 2 ? 0.2 : -0.2, 0}},
                      {"offset", {0.5, 0}}});
  return {{"name", "chain"},
          {"duration", duration},
          {"control_rate", control_rate},
          {"log_rate", log_rate},
          {"reference", {{"type", "line"}, {"speed", 0.5}, {"start", {0, 0, 0}}}},
          {"agents", agents}};
}

}  // namespace testbed::robot::test
