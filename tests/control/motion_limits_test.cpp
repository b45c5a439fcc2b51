// Tests control/motion_limits.*: the inputs that keep a robot within its speed and
// acceleration limits over one period.
#include "control/motion_limits.h"

#include <gtest/gtest.h>

#include <random>

namespace testbed::control {
namespace {

constexpr double kDt = 0.01;

BodyInputs asking(const RobotParams& p, double v, double omega, double a, double alpha) {
  return {p.m * a + p.eta * v, p.J * alpha + p.gamma * omega};
}

TEST(MotionLimits, WithinTheLimitsNothingChanges) {
  const RobotParams p = agent1_params();
  const BodyInputs u = asking(p, 0.5, 0.2, 0.3, -1.0);
  const LimitedInputs out = limit_motion(p, 0.5, 0.2, u, kDt);
  EXPECT_FALSE(out.limited);
  EXPECT_EQ(out.u.u1, u.u1);  // bit for bit
  EXPECT_EQ(out.u.u2, u.u2);
}

TEST(MotionLimits, AccelerationsAreClampedToTheirBounds) {
  const RobotParams p = agent1_params();
  const LimitedInputs out = limit_motion(p, 0.2, 0.1, asking(p, 0.2, 0.1, 40, -90), kDt);
  EXPECT_TRUE(out.limited);
  EXPECT_NEAR(linear_acceleration(p, 0.2, out.u.u1), p.max_accel, 1e-12);
  EXPECT_NEAR(angular_acceleration(p, 0.1, out.u.u2), -p.max_alpha, 1e-12);
}

TEST(MotionLimits, NearTheSpeedLimitOnlyWhatReachesItInOnePeriod) {
  const RobotParams p = agent1_params();
  const double v = p.max_speed - 0.001;
  const LimitedInputs out = limit_motion(p, v, 0, asking(p, v, 0, 0.5, 0), kDt);
  EXPECT_NEAR(v + linear_acceleration(p, v, out.u.u1) * kDt, p.max_speed, 1e-12);
}

TEST(MotionLimits, AboveALimitItSlowsAtTheLargestDecelerationAllowed) {
  const RobotParams p = agent1_params();
  const double v = 3.0, omega = -5.0;
  const LimitedInputs out = limit_motion(p, v, omega, asking(p, v, omega, 2, -2), kDt);
  EXPECT_NEAR(linear_acceleration(p, v, out.u.u1), -p.max_accel, 1e-12);
  EXPECT_NEAR(angular_acceleration(p, omega, out.u.u2), p.max_alpha, 1e-12);
}

TEST(MotionLimits, RandomInputsStayWithinTheBoxAndTheSpeedLimit) {
  const RobotParams p = agent2_params();
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> speed(-1.0, 1.0), acc(-50, 50);
  for (int i = 0; i < 10000; ++i) {
    const double v = speed(rng) * p.max_speed, w = speed(rng) * p.max_omega;
    const LimitedInputs out = limit_motion(p, v, w, asking(p, v, w, acc(rng), acc(rng)), kDt);
    const double a = linear_acceleration(p, v, out.u.u1);
    const double alpha = angular_acceleration(p, w, out.u.u2);
    ASSERT_LE(std::abs(a), p.max_accel + 1e-9);
    ASSERT_LE(std::abs(alpha), p.max_alpha + 1e-9);
    ASSERT_LE(std::abs(v + a * kDt), p.max_speed + 1e-9);
    ASSERT_LE(std::abs(w + alpha * kDt), p.max_omega + 1e-9);
  }
}

TEST(RobotParamsLimits, MustBePositiveAndFinite) {
  RobotParams p = agent1_params();
  p.max_speed = 0;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = agent1_params();
  p.max_alpha = std::numeric_limits<double>::infinity();
  EXPECT_THROW(p.validate(), std::invalid_argument);
}

}  // namespace
}  // namespace testbed::control
