// Tests of control/plant.* and control/robot_params.*.
#include "control/plant.h"

#include <gtest/gtest.h>

#include <cmath>

namespace testbed::control {
namespace {

TEST(RobotParams, TableOneValues) {
  const RobotParams a1 = agent1_params(), a2 = agent2_params();
  EXPECT_EQ(a1.m, 27);
  EXPECT_EQ(a1.eta, 18.0);
  EXPECT_EQ(a1.J, 1.42);
  EXPECT_EQ(a1.gamma, 9.47);
  EXPECT_EQ(a1.l, 0.23);
  EXPECT_EQ(a1.r, 0.101);
  EXPECT_EQ(a2.m, 25);
  EXPECT_EQ(a2.eta, 13.37);
  EXPECT_EQ(a2.J, 1.03);
  EXPECT_EQ(a2.gamma, 5.51);
  EXPECT_EQ(a2.l, 0.203);
  EXPECT_EQ(a2.r, 0.10);
  EXPECT_FALSE(a1.max_torque.has_value());
  EXPECT_NO_THROW(a1.validate());
  EXPECT_TRUE(builtin_robot("agent2").has_value());
  EXPECT_FALSE(builtin_robot("agent3").has_value());
}

TEST(RobotParams, ValidationNamesTheField) {
  RobotParams p = agent1_params();
  p.m = -1;
  try {
    p.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "m: must be in 0.01..10000 kg (got -1)");
  }
  p = agent1_params();
  p.max_torque = 0;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = agent1_params();
  p.r = NAN;
  EXPECT_THROW(p.validate(), std::invalid_argument);
}

TEST(Plant, TorqueMapsAreInverse) {
  const RobotParams p = agent2_params();
  const WheelTorques tau{1.3, -0.4};
  const WheelTorques back = to_torques(p, to_inputs(p, tau));
  EXPECT_NEAR(back.right, tau.right, 1e-14);
  EXPECT_NEAR(back.left, tau.left, 1e-14);
  const BodyInputs u = to_inputs(p, {1, 1});
  EXPECT_NEAR(u.u1, 2 / p.r, 1e-12);
  EXPECT_EQ(u.u2, 0);
}

TEST(Plant, Rk4MatchesClosedFormSpeedUnderConstantInput) {
  // m v̇ = −η v + u1 with u1 constant: v(t) = u1/η (1 − e^{−η t / m}).
  const RobotParams p = agent1_params();
  RobotState s;
  const BodyInputs u{36, 0};
  double dist = 0;
  for (int i = 0; i < 1000; ++i) {
    double ds = 0;
    s = rk4_step(p, s, u, 1e-3, &ds);
    dist += ds;
  }
  const double vinf = 36 / p.eta, tau = p.m / p.eta;
  EXPECT_NEAR(s.v, vinf * (1 - std::exp(-1 / tau)), 1e-12);
  EXPECT_NEAR(dist, vinf * (1 - tau * (1 - std::exp(-1 / tau))), 1e-12);
  EXPECT_NEAR(s.x, dist, 1e-12);  // straight line
}

}  // namespace
}  // namespace testbed::control
