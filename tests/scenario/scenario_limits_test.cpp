// Limits on what a scenario may ask for (docs/reliability.md, "Limits").
#include <gtest/gtest.h>

#include <string>

#include "scenario/scenario.h"

namespace testbed::scenario {
namespace {

using nlohmann::json;

json scenario_with_agents(int count) {
  json agents = json::array();
  for (int i = 0; i < count; ++i) {
    std::string id = "r";
    id += std::to_string(i);
    agents.push_back(
        {{"id", id}, {"robot", "agent1"}, {"leader", "reference"}, {"start", {0, 0, 0}}});
  }
  return {{"name", "many"},
          {"duration", 1},
          {"reference", {{"type", "circle"}, {"speed", 0.5}, {"turn_rate", 0.1}}},
          {"agents", agents}};
}

// A request body may hold thousands of agents; the parser's and the server's work grows
// with their square, on the server's io thread.
TEST(ScenarioLimits, AtMost256Agents) {
  try {
    parse_scenario(scenario_with_agents(257), "s.json");
    FAIL() << "257 agents were accepted";
  } catch (const ScenarioError& e) {
    EXPECT_STREQ(e.what(), "s.json: agents: at most 256 agents (got 257)");
  }
  EXPECT_EQ(parse_scenario(scenario_with_agents(256), "s.json").agents.size(), 256u);
}

}  // namespace
}  // namespace testbed::scenario
