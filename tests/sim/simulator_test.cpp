// Tests of sim/simulator.*: the paper's scenarios run offline (spec section 5).
#include "sim/simulator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>

#include "scenario/scenario.h"

namespace testbed::sim {
namespace {

const std::string kScenarios = std::string(TESTBED_SOURCE_DIR) + "/scenarios/";

nlohmann::json load_json(const std::string& file) {
  return scenario::load_scenario_file(kScenarios + file).source_json;
}

// Runs until t >= t_stop and returns |e| of every agent at that tick.
std::vector<double> errors_at(const scenario::Scenario& sc, double t_stop) {
  Simulator sim(sc);
  std::vector<double> err(sc.agents.size(), NAN);
  const std::function<void(const AgentTick&)> grab = [&](const AgentTick& k) {
    err[k.agent] = k.out.e.norm();
  };
  while (!sim.done() && sim.time() < t_stop - 1e-9) sim.step();
  sim.step(&grab);
  return err;
}

TEST(Simulator, CirclePentagonConvergesBy30Seconds) {
  const scenario::Scenario sc = scenario::load_scenario_file(kScenarios + "circle_pentagon.json");
  ASSERT_EQ(sc.agents.size(), 4u);
  const std::vector<double> err = errors_at(sc, 30.0);
  for (std::size_t i = 0; i < err.size(); ++i) EXPECT_LT(err[i], 1e-6) << sc.agents[i].id;
}

TEST(Simulator, EvaluationOrderDoesNotDependOnFileOrder) {
  nlohmann::json j = load_json("circle_pentagon.json");
  j["duration"] = 5.0;
  const scenario::Scenario ordered = scenario::parse_scenario(j, "ordered");
  std::reverse(j["agents"].begin(), j["agents"].end());  // followers listed first
  const scenario::Scenario reversed = scenario::parse_scenario(j, "reversed");
  const auto a = errors_at(ordered, 5.0), b = errors_at(reversed, 5.0);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[a.size() - 1 - i]);
}

TEST(Simulator, RobotsStartAtRestAtTheirStartPose) {
  const scenario::Scenario sc = scenario::load_scenario_file(kScenarios + "circle_pentagon.json");
  Simulator sim(sc);
  for (std::size_t i = 0; i < sc.agents.size(); ++i) {
    const auto& s = sim.true_state(i);
    EXPECT_EQ(s.x, sc.agents[i].start.x);
    EXPECT_EQ(s.y, sc.agents[i].start.y);
    EXPECT_EQ(s.v, 0.0);
    EXPECT_EQ(s.omega, 0.0);
  }
}

// One follower of the circle (R = 5 m) at offset (0.5, 0.8), run to convergence; returns
// its distance to the circle's centre.
double final_radius(const std::string& ly_comp, double turn) {
  nlohmann::json j = load_json("circle_pentagon.json");
  j["duration"] = 60.0;
  j["control_rate"] = 200;
  j["log_rate"] = 200;
  j["reference"]["turn_rate"] = turn;
  j["agents"] = nlohmann::json::array({j["agents"][0]});
  j["agents"][0]["ly_comp"] = ly_comp;
  const scenario::Scenario sc = scenario::parse_scenario(j, "parallel");
  Simulator sim(sc);
  while (!sim.done()) sim.step();
  const double R = 0.5 / std::abs(turn);
  const Eigen::Vector2d centre(0, turn > 0 ? R : -R);
  return (sim.true_state(0).position() - centre).norm();
}

// At e = 0 the follower turns about the leader's centre with the leader at (LX, LY) of
// its frame, so its radius is |LY + sign(Rc) sqrt(R² − LX²)|. The exact LYcomp makes
// that the parallel circle R ± Lyoff up to the safety length L's share
// (sqrt(R² − λ²) − sqrt(R² − LX²) = 5.3 mm here); without compensation it is 30 mm off.
TEST(Simulator, ExactCompensationPutsFollowerOnTheParallelCircle) {
  const double R = 5, lam = 0.5, lx = 0.55, lyoff = 0.8;
  const double comp = R - std::sqrt(R * R - lam * lam);
  for (double turn : {0.1, -0.1}) {
    const double sgn = turn > 0 ? 1 : -1;
    const double parallel = std::abs(sgn * R + lyoff);  // the follower is right of its leader
    const double ly = lyoff + sgn * comp;
    const double exact_radius = final_radius("exact", turn);
    EXPECT_NEAR(exact_radius, std::abs(ly + sgn * std::sqrt(R * R - lx * lx)), 1e-6) << turn;
    EXPECT_NEAR(exact_radius, parallel, 0.006) << turn;
    const double none_radius = final_radius("none", turn);
    EXPECT_GT(std::abs(none_radius - parallel), 0.025) << turn;
  }
}

TEST(Simulator, CornerIsTrackedAfterTheTurn) {
  // Pure tracking of a corner the unicycle cannot turn (spec sections 3, 4): after the
  // corner the point L ahead of the robot is back on the path.
  const scenario::Scenario sc = scenario::load_scenario_file(kScenarios + "corner_tracking.json");
  const double tc = sc.reference.t_corner;
  Simulator sim(sc);
  double max_after = 0, max_during = 0;
  Eigen::Vector2d robot_at_end, ref_at_end;
  const std::function<void(const AgentTick&)> watch = [&](const AgentTick& k) {
    const double e = k.out.e.norm();
    if (k.t >= tc + 2) max_after = std::max(max_after, e);
    if (std::abs(k.t - tc) < 1) max_during = std::max(max_during, e);
    robot_at_end = k.state.position();
    ref_at_end = k.leader_point;
  };
  while (!sim.done()) sim.step(&watch);
  EXPECT_LT(max_after, 1e-3);
  EXPECT_GT(max_during, max_after);  // the turn itself is not feasible
  // With e = 0 the robot is exactly L behind the path point.
  EXPECT_NEAR((robot_at_end - ref_at_end).norm(), sc.agents[0].follower.gains.L, 1e-3);
}

// Odometry with an additive ζ and an absolute fix every N periods (spec section 6):
// the ultimate bound on |z| grows about linearly in N (Theorem 2).
double max_z_with_fix_every(int n) {
  nlohmann::json j = load_json("circle_pentagon.json");
  j["duration"] = 40.0;
  j["agents"] = nlohmann::json::array({j["agents"][0]});
  j["agents"][0]["odometry"] = {{"ticks_per_rev", 0}, {"zeta", 1e-5}, {"fix_every", n}};
  const scenario::Scenario sc = scenario::parse_scenario(j, "odometry");
  Simulator sim(sc);
  while (!sim.done()) sim.step();
  return sim.stats()[0].max_z_2nd_half;
}

TEST(Simulator, OdometryErrorBoundGrowsLinearlyInFixPeriod) {
  const std::vector<int> ns = {10, 20, 40, 80, 160};
  std::vector<double> z;
  for (int n : ns) z.push_back(max_z_with_fix_every(n));
  for (std::size_t i = 1; i < ns.size(); ++i) {
    const double ratio = z[i] / z[i - 1];  // N doubles each time
    EXPECT_GT(ratio, 1.6) << "N " << ns[i];
    EXPECT_LT(ratio, 2.4) << "N " << ns[i];
  }
}

TEST(Simulator, StatsOfTorqueLimitedRobot) {
  nlohmann::json j = load_json("circle_pentagon.json");
  j["duration"] = 10.0;
  j["robots"] = {{"weak",
                  {{"m", 27},
                   {"J", 1.42},
                   {"eta", 18.0},
                   {"gamma", 9.47},
                   {"l", 0.23},
                   {"r", 0.101},
                   {"max_torque", 2.0}}}};
  for (auto& a : j["agents"]) a["robot"] = "weak";
  const scenario::Scenario sc = scenario::parse_scenario(j, "weak");
  Simulator sim(sc);
  while (!sim.done()) sim.step();
  for (const AgentStats& s : sim.stats()) {
    EXPECT_LE(s.max_torque, 2.0);
    EXPECT_GT(s.time_at_torque_limit, 0.0);
  }
}

}  // namespace
}  // namespace testbed::sim
