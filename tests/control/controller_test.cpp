// Tests of control/controller.*: the leader–follower law of spec section 2.
#include "control/controller.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>

#include "control/diagnostics.h"
#include "control/plant.h"

namespace testbed::control {
namespace {

// The closed loop in continuous time: the control is re-evaluated at every RK4 stage,
// so V2 along it can be compared with Theorem 1's derivative.
struct ClosedLoop {
  RobotParams params = agent1_params();
  FollowerConfig config;
  std::function<LeaderInfo(double)> leader;

  RobotState f(double t, const RobotState& s) const {
    return derivative(params, s, compute_control(params, config, s, leader(t)).u);
  }
  RobotState step(double t, const RobotState& s, double h) const {
    auto add = [](const RobotState& a, double k, const RobotState& d) {
      return RobotState{a.x + k * d.x, a.y + k * d.y, a.theta + k * d.theta, a.v + k * d.v,
                        a.omega + k * d.omega};
    };
    const RobotState k1 = f(t, s), k2 = f(t + h / 2, add(s, h / 2, k1)),
                     k3 = f(t + h / 2, add(s, h / 2, k2)), k4 = f(t + h, add(s, h, k3));
    RobotState n = add(s, h / 6, k1);
    n = add(n, h / 3, k2);
    n = add(n, h / 3, k3);
    return add(n, h / 6, k4);
  }
  double V2(double t, const RobotState& s) const {
    return lyapunov(config.gains, compute_control(params, config, s, leader(t))).V2;
  }
  double V2_dot_predicted(double t, const RobotState& s) const {
    return lyapunov(config.gains, compute_control(params, config, s, leader(t))).V2_dot;
  }
};

// Largest relative mismatch of dV2/dt (central difference) against −Ke|e|² − Kz|z|².
double max_v2_mismatch(const ClosedLoop& cl, RobotState s, double t_end) {
  const double h = 1e-3, fd = 1e-5;
  double worst = 0;
  for (double t = 0; t < t_end; t += h) {
    if (std::fmod(t, 0.25) < h) {
      const RobotState sp = cl.step(t, s, fd), sm = cl.step(t, s, -fd);
      const double measured = (cl.V2(t + fd, sp) - cl.V2(t - fd, sm)) / (2 * fd);
      const double predicted = cl.V2_dot_predicted(t, s);
      worst = std::max(worst, std::abs(measured - predicted) / std::max(1e-9, std::abs(predicted)));
    }
    s = cl.step(t, s, h);
  }
  return worst;
}

TEST(Controller, V2DotMatchesTheorem1OnCircleWithOffsets) {
  ClosedLoop cl;
  cl.config.lx_off = 0.5;
  cl.config.ly_off = 0.8;
  cl.config.ly_comp = LyCompMode::kSmooth;
  const CircleTrajectory circle(0.5, 0.1, 0, 0, 0);
  cl.leader = [&](double t) { return leader_from_reference(circle.sample(t)); };
  EXPECT_LT(max_v2_mismatch(cl, {0.3, -1.5, 0, 0, 0}, 10.0), 1e-5);
}

TEST(Controller, V2DotMatchesTheorem1OnLemniscateWithLyDerivatives) {
  ClosedLoop cl;
  cl.config.lx_off = 0.5;
  cl.config.ly_off = 0.5;
  cl.config.ly_comp = LyCompMode::kSmooth;
  cl.config.ly_derivatives = true;
  const LemniscateTrajectory lem(10, 0.1);
  cl.leader = [&](double t) { return leader_from_reference(lem.sample(t)); };
  EXPECT_LT(max_v2_mismatch(cl, {10.9, -1, M_PI / 2, 0, 0}, 20.0), 1e-5);
}

TEST(Controller, NeglectingLyDerivativesBreaksTheorem1WhereCurvatureChanges) {
  // Remark 3 of the paper: with L̇Y, L̈Y neglected V̇2 is no longer exactly −Ke|e|² − Kz|z|².
  ClosedLoop cl;
  cl.config.lx_off = 0.5;
  cl.config.ly_off = 0.5;
  cl.config.ly_comp = LyCompMode::kSmooth;
  const LemniscateTrajectory lem(10, 0.1);
  cl.leader = [&](double t) { return leader_from_reference(lem.sample(t)); };
  EXPECT_GT(max_v2_mismatch(cl, {10.9, -1, M_PI / 2, 0, 0}, 20.0), 1e-3);
}

// Independent transcription of the pure-tracking law (spec section 3: LX = L, LY = 0).
ControlOutput pure_tracking_by_hand(const RobotParams& p, const Gains& g, const RobotState& s,
                                    const LeaderInfo& li) {
  using Eigen::Matrix2d;
  using Eigen::Vector2d;
  Matrix2d R, S;
  R << std::cos(s.theta), std::sin(s.theta), -std::sin(s.theta), std::cos(s.theta);
  S << 0, -s.omega, s.omega, 0;
  ControlOutput o;
  o.e = R * (s.position() - li.p) + Vector2d(g.L, 0);
  const Vector2d av(s.v, g.L * s.omega);
  o.e_dot = -S * o.e + av - R * li.dp;
  o.z = av - (R * li.dp - g.Ke * o.e);
  const Vector2d h = Vector2d(-p.eta / p.m * s.v, -p.gamma * g.L / p.J * s.omega) + S * R * li.dp -
                     R * li.ddp + g.Ke * o.e_dot + o.e;
  const Vector2d w = -h - g.Kz * o.z;
  o.u = {p.m * w.x(), p.J / g.L * w.y()};
  return o;
}

TEST(Controller, PureTrackingIsTheGeneralLawWithZeroOffsets) {
  const RobotParams p = agent2_params();
  const Gains g;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-2, 2);
  for (int i = 0; i < 200; ++i) {
    const RobotState s{u(rng), u(rng), u(rng), u(rng), u(rng)};
    LeaderInfo li;
    li.p = {u(rng), u(rng)};
    li.dp = {u(rng), u(rng)};
    li.ddp = {u(rng), u(rng)};
    li.vd = li.dp.norm();
    li.omegad = u(rng);
    const ControlOutput a = compute_control(p, pure_tracking(g), s, li);
    FollowerConfig zero_exact;
    zero_exact.ly_comp = LyCompMode::kExact;  // λ = 0: LYcomp vanishes
    const ControlOutput b = compute_control(p, zero_exact, s, li);
    const ControlOutput c = pure_tracking_by_hand(p, g, s, li);
    EXPECT_DOUBLE_EQ(a.u.u1, b.u.u1);
    EXPECT_DOUBLE_EQ(a.u.u2, b.u.u2);
    EXPECT_NEAR(a.u.u1, c.u.u1, 1e-9 * (1 + std::abs(c.u.u1)));
    EXPECT_NEAR(a.u.u2, c.u.u2, 1e-9 * (1 + std::abs(c.u.u2)));
    EXPECT_NEAR((a.e - c.e).norm(), 0, 1e-12);
    EXPECT_NEAR((a.z - c.z).norm(), 0, 1e-9);
  }
}

TEST(Controller, ErrorIsZeroWhenLeaderSitsAtTheOffsetPoint) {
  FollowerConfig c;
  c.lx_off = 0.5;
  c.ly_off = -0.3;
  const RobotState s{1, 2, 0.7, 0, 0};
  const double lx = c.lx_off + c.gains.L;
  LeaderInfo li;
  li.p = s.position() + lx * Eigen::Vector2d(std::cos(0.7), std::sin(0.7)) +
         c.ly_off * Eigen::Vector2d(-std::sin(0.7), std::cos(0.7));
  const ControlOutput o = compute_control(agent1_params(), c, s, li);
  EXPECT_NEAR(o.e.norm(), 0, 1e-12);
  EXPECT_DOUBLE_EQ(o.lx, lx);
  EXPECT_DOUBLE_EQ(o.ly, -0.3);
}

TEST(Controller, TorqueLimitClampsEachWheelAndRecomputesInputs) {
  RobotParams p = agent1_params();
  p.max_torque = 0.5;
  const RobotState s{0, 0, 0, 0, 0};
  LeaderInfo li;
  li.p = {3, 1};  // far away: large torques asked for
  const ControlOutput o = compute_control(p, FollowerConfig{}, s, li);
  ASSERT_TRUE(o.saturated);
  EXPECT_LE(std::abs(o.tau.right), 0.5);
  EXPECT_LE(std::abs(o.tau.left), 0.5);
  const WheelTorques asked = to_torques(p, o.u_cmd);
  EXPECT_DOUBLE_EQ(o.tau.right, std::clamp(asked.right, -0.5, 0.5));
  EXPECT_DOUBLE_EQ(o.tau.left, std::clamp(asked.left, -0.5, 0.5));
  const BodyInputs back = to_inputs(p, o.tau);
  EXPECT_DOUBLE_EQ(o.u.u1, back.u1);
  EXPECT_DOUBLE_EQ(o.u.u2, back.u2);
  p.max_torque = 1e6;
  EXPECT_FALSE(compute_control(p, FollowerConfig{}, s, li).saturated);
}

TEST(Controller, SmoothRefusesLambdaOutsideItsFit) {
  FollowerConfig c;
  c.ly_comp = LyCompMode::kSmooth;
  for (double lambda : {0.0, 0.9, 1.2}) {
    c.lx_off = lambda;
    try {
      c.validate();
      FAIL() << "accepted lambda " << lambda;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("ly_comp: smooth needs 0 < Lxoff < 0.9 m"),
                std::string::npos)
          << e.what();
    }
  }
  c.lx_off = 0.5;
  EXPECT_NO_THROW(c.validate());
}

TEST(Controller, ValidationNamesTheField) {
  FollowerConfig c;
  c.gains.Kz = 0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = {};
  c.lx_off = -1;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = {};
  c.ly_comp = LyCompMode::kExact;
  c.ly_derivatives = true;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = {};
  c.ly_off = NAN;
  EXPECT_THROW(c.validate(), std::invalid_argument);
}

TEST(LeaderInfo, CircleHasConstantSpeedAndTurnRate) {
  const CircleTrajectory circle(0.5, 0.1, 1, 2, 0.3);
  for (double t : {0.0, 3.0, 17.5}) {
    const LeaderInfo li = leader_from_reference(circle.sample(t));
    EXPECT_NEAR(li.vd, 0.5, 1e-12);
    EXPECT_NEAR(li.omegad, 0.1, 1e-12);
    EXPECT_NEAR(li.vd_dot, 0, 1e-12);
    EXPECT_NEAR(li.omegad_dot, 0, 1e-12);
    EXPECT_NEAR(li.vd_ddot, 0, 1e-12);
    EXPECT_NEAR(li.omegad_ddot, 0, 1e-12);
  }
}

TEST(LeaderInfo, LemniscateRatesMatchFiniteDifferences) {
  const LemniscateTrajectory lem(10, 0.1);
  const double h = 1e-4;
  for (double t : {1.0, 7.0, 15.7, 30.0}) {
    auto at = [&](double tt) { return leader_from_reference(lem.sample(tt)); };
    const LeaderInfo m = at(t - h), c = at(t), p = at(t + h);
    EXPECT_NEAR(c.vd_dot, (p.vd - m.vd) / (2 * h), 1e-7);
    EXPECT_NEAR(c.omegad_dot, (p.omegad - m.omegad) / (2 * h), 1e-7);
    EXPECT_NEAR(c.vd_ddot, (p.vd_dot - m.vd_dot) / (2 * h), 1e-7);
    EXPECT_NEAR(c.omegad_ddot, (p.omegad_dot - m.omegad_dot) / (2 * h), 1e-7);
  }
}

TEST(LeaderInfo, RobotLeaderUsesItsCurrentInput) {
  const RobotParams p = agent1_params();
  const RobotState s{1, 1, M_PI / 2, 0.4, 0.2};
  const BodyInputs u{30, 2};
  const LeaderInfo li = leader_from_robot(p, s, u);
  const double vdot = (-p.eta * 0.4 + 30) / p.m;
  EXPECT_NEAR(li.dp.x(), 0, 1e-15);
  EXPECT_NEAR(li.dp.y(), 0.4, 1e-15);
  EXPECT_NEAR(li.ddp.x(), -0.4 * 0.2, 1e-15);  // v ω (−sin θ)
  EXPECT_NEAR(li.ddp.y(), vdot, 1e-15);
  EXPECT_DOUBLE_EQ(li.vd, 0.4);
  EXPECT_DOUBLE_EQ(li.omegad, 0.2);
}

TEST(LeaderInfo, ReferenceAtRestHasZeroSpeedAndTurnRate) {
  ReferenceSample r;
  r.ddp = {1, 0};
  const LeaderInfo li = leader_from_reference(r);
  EXPECT_EQ(li.vd, 0);
  EXPECT_EQ(li.omegad, 0);
}

}  // namespace
}  // namespace testbed::control
