// What a valid scenario parses to: defaults, units, the leader order, the shipped files.
#include "scenario/scenario.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "tests/scenario/scenario_test_util.h"

namespace testbed::scenario {
namespace {

using nlohmann::json;
using namespace testbed::scenario::test;
constexpr double kPi = std::numbers::pi;

TEST(Scenario, Defaults) {
  const Scenario s = parse_scenario(json::parse(R"({
    "name": "min", "duration": 2,
    "reference": {"type": "circle", "speed": 0.5, "turn_rate": 0.1},
    "agents": [{"id": "a", "robot": "agent2", "leader": "reference", "start": [0, 0, 0]}]
  })"),
                                    "min.json");
  EXPECT_EQ(s.control_rate, 100);
  EXPECT_EQ(s.substeps, 1);
  EXPECT_EQ(s.log_rate, 100);
  EXPECT_EQ(s.stream_rate, 50);
  EXPECT_DOUBLE_EQ(s.hold_timeout, 0.25);
  EXPECT_DOUBLE_EQ(s.stop_timeout, 1.0);
  EXPECT_DOUBLE_EQ(s.divergence_bound, 5.0);
  EXPECT_EQ(s.leader_loss, LeaderLossPolicy::kStop);
  EXPECT_DOUBLE_EQ(s.gains.Ke, 1.5);
  EXPECT_DOUBLE_EQ(s.gains.Kz, 10);
  EXPECT_DOUBLE_EQ(s.gains.L, 0.05);
  EXPECT_TRUE(s.robots.empty());
  EXPECT_DOUBLE_EQ(s.reference.start.x, 0);
  EXPECT_DOUBLE_EQ(s.reference.start.theta, 0);
  ASSERT_EQ(s.agents.size(), 1u);
  const AgentSpec& a = s.agents[0];
  EXPECT_TRUE(a.follows_reference());
  EXPECT_DOUBLE_EQ(a.params.m, control::agent2_params().m);
  EXPECT_DOUBLE_EQ(a.follower.lx_off, 0);
  EXPECT_DOUBLE_EQ(a.follower.ly_off, 0);
  EXPECT_EQ(a.follower.ly_comp, control::LyCompMode::kNone);
  EXPECT_FALSE(a.follower.ly_derivatives);
  EXPECT_DOUBLE_EQ(a.follower.gains.Kz, 10);
  EXPECT_FALSE(a.odometry.has_value());
}

TEST(Scenario, LogRateZeroMeansControlRate) {
  json j = base();
  j["log_rate"] = 0;
  EXPECT_EQ(parse_scenario(j, "s.json").log_rate, 100);
  j["control_rate"] = 100.0;  // a whole number written as a float is fine
  EXPECT_EQ(parse_scenario(j, "s.json").control_rate, 100);
}

TEST(Scenario, CornerDefaults) {
  json j = base();
  j["reference"] = json::parse(kCorner);
  const ReferenceSpec r = parse_scenario(j, "s.json").reference;
  EXPECT_EQ(r.type, ReferenceType::kCorner);
  EXPECT_EQ(r.corner, Eigen::Vector2d::Zero());
  EXPECT_DOUBLE_EQ(r.k, 0.015625);
  EXPECT_DOUBLE_EQ(r.t_corner, 4);
}

TEST(Scenario, DegreesBecomeRadians) {
  json j = base();
  j["reference"] = json::parse(R"({"type": "line", "speed": 1, "start": [1, 2, 180]})");
  const Scenario s = parse_scenario(j, "s.json");
  EXPECT_EQ(s.reference.type, ReferenceType::kLine);
  EXPECT_DOUBLE_EQ(s.reference.start.x, 1);
  EXPECT_DOUBLE_EQ(s.reference.start.y, 2);
  EXPECT_DOUBLE_EQ(s.reference.start.theta, kPi);
  EXPECT_DOUBLE_EQ(s.agents[0].start.theta, kPi / 2);
  EXPECT_DOUBLE_EQ(s.agents[1].start.theta, -kPi / 4);
  EXPECT_DOUBLE_EQ(s.agents[1].start.x, 1);

  j["reference"] = json::parse(R"({"type": "corner", "corner": [1, 2], "in_heading": -90,
                                   "out_heading": 45, "t_corner": 3, "k": 0.01})");
  const ReferenceSpec c = parse_scenario(j, "s.json").reference;
  EXPECT_DOUBLE_EQ(c.in_heading, -kPi / 2);
  EXPECT_DOUBLE_EQ(c.out_heading, kPi / 4);
  EXPECT_EQ(c.corner, Eigen::Vector2d(1, 2));
  EXPECT_DOUBLE_EQ(c.k, 0.01);
  // A rate is SI already: turn_rate stays in rad/s.
  EXPECT_DOUBLE_EQ(parse_scenario(base(), "s.json").reference.turn_rate, 0.1);
}

TEST(Scenario, AgentGainsOverrideScenarioGainsKeyByKey) {
  const Scenario s = parse_scenario(base(), "s.json");
  EXPECT_DOUBLE_EQ(s.gains.Ke, 2);
  EXPECT_DOUBLE_EQ(s.gains.Kz, 10);
  const control::Gains& g0 = s.agents[0].follower.gains;
  EXPECT_DOUBLE_EQ(g0.Ke, 2);
  EXPECT_DOUBLE_EQ(g0.Kz, 10);
  EXPECT_DOUBLE_EQ(g0.L, 0.05);
  const control::Gains& g1 = s.agents[1].follower.gains;
  EXPECT_DOUBLE_EQ(g1.Ke, 2);
  EXPECT_DOUBLE_EQ(g1.Kz, 12);
  EXPECT_DOUBLE_EQ(g1.L, 0.05);
}

TEST(Scenario, BaseFieldsAreResolved) {
  const Scenario s = parse_scenario(base(), "s.json");
  EXPECT_EQ(s.log_rate, 50);
  ASSERT_EQ(s.robots.count("small"), 1u);
  const AgentSpec& a2 = s.agents[1];
  EXPECT_EQ(a2.robot, "small");
  EXPECT_DOUBLE_EQ(a2.params.m, 4.2);
  ASSERT_TRUE(a2.params.max_torque.has_value());
  EXPECT_DOUBLE_EQ(*a2.params.max_torque, 1.2);
  ASSERT_TRUE(a2.odometry.has_value());
  EXPECT_EQ(a2.odometry->encoder.ticks_per_rev, 2048);
  EXPECT_DOUBLE_EQ(a2.odometry->encoder.zeta, 1e-4);
  EXPECT_DOUBLE_EQ(a2.odometry->encoder.noise, 0);
  EXPECT_EQ(a2.odometry->encoder.seed, 7u);
  EXPECT_EQ(a2.odometry->fix_every, 100);
  EXPECT_EQ(s.agents[0].follower.ly_comp, control::LyCompMode::kSmooth);
  EXPECT_DOUBLE_EQ(s.agents[0].follower.ly_off, 0.8);
  EXPECT_EQ(s.agent_index("a2"), 1);
  EXPECT_EQ(s.agent_index("nobody"), -1);
}

TEST(Scenario, LiveSettings) {
  json j = base();
  j["hold_timeout"] = 0.5;
  j["stop_timeout"] = 0.5;
  j["leader_loss"] = "reference";
  j["stream_rate"] = 20;
  j["divergence_bound"] = 2.5;
  const Scenario s = parse_scenario(j, "s.json");
  EXPECT_DOUBLE_EQ(s.divergence_bound, 2.5);
  EXPECT_DOUBLE_EQ(s.hold_timeout, 0.5);
  EXPECT_DOUBLE_EQ(s.stop_timeout, 0.5);
  EXPECT_EQ(s.leader_loss, LeaderLossPolicy::kReference);
  EXPECT_EQ(s.stream_rate, 20);
}

TEST(Scenario, MakeTrajectoryStartsWhereTheSpecSays) {
  ReferenceSpec c;
  c.type = ReferenceType::kCircle;
  c.speed = 0.5;
  c.turn_rate = 0.1;
  c.start = {1, 2, kPi / 2};
  const control::ReferenceSample sc = make_trajectory(c)->sample(0);
  EXPECT_NEAR(sc.p.x(), 1, 1e-12);
  EXPECT_NEAR(sc.p.y(), 2, 1e-12);
  EXPECT_NEAR(sc.dp.y(), 0.5, 1e-12);

  ReferenceSpec l;
  l.type = ReferenceType::kLemniscate;
  l.a = 10;
  l.c = 0.1;
  const control::ReferenceSample sl = make_trajectory(l)->sample(0);
  EXPECT_NEAR(sl.p.x(), 10, 1e-12);
  EXPECT_NEAR(sl.p.y(), 0, 1e-12);
  EXPECT_GT(sl.dp.y(), 0);  // heading 90°

  ReferenceSpec k;
  k.type = ReferenceType::kCorner;
  k.corner = {1, 1};
  k.in_heading = 0;
  k.out_heading = kPi / 2;
  k.t_corner = 4;
  k.k = 0.015625;
  EXPECT_NEAR(make_trajectory(k)->sample(0).p.x(), -3, 1e-12);
  EXPECT_NEAR(make_trajectory(k)->sample(4).p.y(), 1, 1e-12);

  ReferenceSpec n;
  n.type = ReferenceType::kLine;
  n.speed = 2;
  n.start = {0, 0, kPi};
  EXPECT_NEAR(make_trajectory(n)->sample(1).p.x(), -2, 1e-12);

  ReferenceSpec w;
  w.type = ReferenceType::kWaypoints;
  w.points = {{0, 0, 0}, {1, 1, 0}, {2, 2, 1}};
  EXPECT_NEAR(make_trajectory(w)->sample(1).p.x(), 1, 1e-9);
}

AgentSpec agent(const std::string& id, const std::string& leader) {
  AgentSpec a;
  a.id = id;
  a.leader = leader;
  return a;
}

std::string topo_error(const std::vector<AgentSpec>& agents) {
  try {
    topological_order(agents, "t.json");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Scenario, TopologicalOrderIsStableWhenFollowersComeFirst) {
  const std::vector<AgentSpec> agents = {agent("a3", "a1"), agent("a4", "a2"),
                                         agent("a1", "reference"), agent("a2", "reference")};
  // Each round takes the first ready agent in file order: a1, then a3 (now ready), ...
  EXPECT_EQ(topological_order(agents, "t.json"), (std::vector<std::size_t>{2, 0, 3, 1}));
  const std::vector<AgentSpec> chain = {agent("c", "b"), agent("b", "a"), agent("a", "reference")};
  EXPECT_EQ(topological_order(chain, "t.json"), (std::vector<std::size_t>{2, 1, 0}));
  const std::vector<AgentSpec> flat = {agent("x", "reference"), agent("y", "reference")};
  EXPECT_EQ(topological_order(flat, "t.json"), (std::vector<std::size_t>{0, 1}));
}

TEST(Scenario, EvaluationOrderOfAScenario) {
  json j = base();
  std::swap(j["agents"][0], j["agents"][1]);
  const Scenario s = parse_scenario(j, "s.json");
  EXPECT_EQ(s.agents[0].id, "a2");
  EXPECT_EQ(s.evaluation_order(), (std::vector<std::size_t>{1, 0}));
}

TEST(Scenario, LeaderCycles) {
  EXPECT_EQ(topo_error({agent("a", "a")}), "t.json: agents[0].leader: leader cycle a -> a");
  EXPECT_EQ(topo_error({agent("r", "reference"), agent("a", "b"), agent("b", "a")}),
            "t.json: agents[1].leader: leader cycle a -> b -> a");
  // Reported from the cycle's first agent in file order, even when found through a follower.
  EXPECT_EQ(topo_error({agent("f", "b"), agent("c", "a"), agent("a", "b"), agent("b", "c")}),
            "t.json: agents[1].leader: leader cycle c -> a -> b -> c");
  EXPECT_EQ(topo_error({agent("x", "reference"), agent("s", "s"), agent("y", "x")}),
            "t.json: agents[1].leader: leader cycle s -> s");
}

TEST(Scenario, UnknownLeader) {
  EXPECT_EQ(topo_error({agent("a", "reference"), agent("b", "ghost")}),
            "t.json: agents[1].leader: unknown leader 'ghost'");
  EXPECT_EQ(topo_error({agent("a", "")}), "t.json: agents[0].leader: unknown leader ''");
}

TEST(Scenario, EveryShippedScenarioParses) {
  const std::filesystem::path dir = std::filesystem::path(TESTBED_SOURCE_DIR) / "scenarios";
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".json") continue;
    SCOPED_TRACE(entry.path().string());
    const Scenario s = load_scenario_file(entry.path().string());
    EXPECT_FALSE(s.agents.empty());
    EXPECT_EQ(s.evaluation_order().size(), s.agents.size());
    for (const AgentSpec& a : s.agents) {
      EXPECT_DOUBLE_EQ(a.follower.gains.Ke, 1.5);
      EXPECT_DOUBLE_EQ(a.follower.gains.Kz, 10);
      EXPECT_DOUBLE_EQ(a.follower.gains.L, 0.05);
    }
    ++count;
  }
  EXPECT_GE(count, 5);
}

TEST(Scenario, CirclePentagonIsThePapers) {
  const Scenario s = load_scenario_file(TESTBED_SOURCE_DIR "/scenarios/circle_pentagon.json");
  EXPECT_EQ(s.name, "circle-pentagon");
  EXPECT_DOUBLE_EQ(s.duration, 60);
  EXPECT_EQ(s.control_rate, 1000);
  EXPECT_EQ(s.log_rate, 100);
  EXPECT_EQ(s.reference.type, ReferenceType::kCircle);
  EXPECT_DOUBLE_EQ(s.reference.speed, 0.5);
  EXPECT_DOUBLE_EQ(s.reference.turn_rate, 0.1);
  ASSERT_EQ(s.agents.size(), 4u);
  EXPECT_EQ(s.agents[2].leader, "a1");
  EXPECT_EQ(s.agents[3].leader, "a2");
  EXPECT_DOUBLE_EQ(s.agents[1].follower.ly_off, -0.8);
  EXPECT_DOUBLE_EQ(s.agents[1].params.m, control::agent2_params().m);
  EXPECT_DOUBLE_EQ(s.agents[2].params.m, control::agent1_params().m);
}

TEST(Scenario, CornerTrackingIsPureTracking) {
  const Scenario s = load_scenario_file(TESTBED_SOURCE_DIR "/scenarios/corner_tracking.json");
  ASSERT_EQ(s.agents.size(), 1u);
  EXPECT_DOUBLE_EQ(s.agents[0].follower.lx_off, 0);
  EXPECT_DOUBLE_EQ(s.agents[0].follower.ly_off, 0);
  EXPECT_EQ(s.agents[0].follower.ly_comp, control::LyCompMode::kNone);
  EXPECT_DOUBLE_EQ(s.agents[0].start.theta, -kPi / 2);
  EXPECT_DOUBLE_EQ(s.reference.out_heading, kPi / 2);
}

}  // namespace
}  // namespace testbed::scenario
