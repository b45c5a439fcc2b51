// Tests of control/odometry.*: dead reckoning (eq. 21–22), encoders, Theorem 2.
#include "control/odometry.h"

#include <gtest/gtest.h>

#include <cmath>

namespace testbed::control {
namespace {

// Drives the plant at constant v and ω (inputs that balance friction) and integrates
// the odometry of each period from the true wheel displacements.
struct DriveResult {
  RobotState truth;
  Pose2 estimate;
};
DriveResult drive(double v, double omega, int periods, double dt, EncoderModel* enc) {
  const RobotParams p = agent1_params();
  RobotState s{0.5, -0.2, 0.3, v, omega};
  Pose2 est{s.x, s.y, s.theta};
  const BodyInputs u{p.eta * v, p.gamma * omega};
  for (int i = 0; i < periods; ++i) {
    double ds = 0;
    const double th0 = s.theta;
    s = rk4_step(p, s, u, dt, &ds);
    WheelDisplacements w = wheel_displacements(ds, s.theta - th0, p.l);
    if (enc) w = enc->read(w.right, w.left);
    est = odometry_update(est, w.right, w.left, p.l);
  }
  return {s, est};
}

TEST(Odometry, ExactOnStraightLines) {
  const DriveResult r = drive(0.4, 0.0, 5000, 0.01, nullptr);
  EXPECT_NEAR(r.estimate.x, r.truth.x, 1e-10);
  EXPECT_NEAR(r.estimate.y, r.truth.y, 1e-10);
  EXPECT_NEAR(r.estimate.theta, r.truth.theta, 1e-12);
}

TEST(Odometry, ExactOnArcs) {
  for (double w : {0.1, -0.7, 2.0}) {
    const DriveResult r = drive(0.4, w, 5000, 0.01, nullptr);
    EXPECT_NEAR(r.estimate.x, r.truth.x, 1e-9) << w;
    EXPECT_NEAR(r.estimate.y, r.truth.y, 1e-9) << w;
    EXPECT_NEAR(r.estimate.theta, r.truth.theta, 1e-10) << w;
  }
}

TEST(Odometry, TurningOnTheSpot) {
  const Pose2 p = odometry_update({1, 2, 0}, 0.1, -0.1, 0.2);
  EXPECT_NEAR(p.x, 1, 1e-15);
  EXPECT_NEAR(p.y, 2, 1e-15);
  EXPECT_NEAR(p.theta, 0.5, 1e-15);
}

TEST(Odometry, AdditiveZetaErrorStaysWithinNZeta) {
  const double zeta = 1e-4;
  for (double w : {0.0, 0.3, -1.0}) {
    EncoderModel enc({.ticks_per_rev = 0, .zeta = zeta, .noise = 0, .seed = 1}, 0.101);
    for (int n : {1, 10, 100, 1000}) {
      EncoderModel e = enc;
      const DriveResult r = drive(0.4, w, n, 0.01, &e);
      EXPECT_NEAR(r.estimate.theta, r.truth.theta, 1e-10) << "heading stays exact";
      EXPECT_LE(std::abs(r.estimate.x - r.truth.x), n * zeta * (1 + 1e-9)) << w << " " << n;
      EXPECT_LE(std::abs(r.estimate.y - r.truth.y), n * zeta * (1 + 1e-9)) << w << " " << n;
    }
  }
}

TEST(Odometry, AdditiveZetaOnAStraightLineGivesExactlyNZeta) {
  EncoderModel enc({.ticks_per_rev = 0, .zeta = 2e-4, .noise = 0, .seed = 1}, 0.101);
  const DriveResult r = drive(0.4, 0.0, 500, 0.01, &enc);
  const double along =
      (r.estimate.x - r.truth.x) * std::cos(0.3) + (r.estimate.y - r.truth.y) * std::sin(0.3);
  EXPECT_NEAR(along, 500 * 2e-4, 1e-9);
}

TEST(Encoder, QuantisationErrorIsBelowOneTick) {
  const double r = 0.1;
  EncoderModel enc({.ticks_per_rev = 1024, .zeta = 0, .noise = 0, .seed = 1}, r);
  const double tick = 2 * M_PI * r / 1024;
  double total_true = 0, total_meas = 0;
  for (int i = 0; i < 10000; ++i) {
    const double d = 0.0007 + 1e-5 * (i % 7);
    total_true += d;
    total_meas += enc.read(d, -d).right;
    ASSERT_LE(total_true - total_meas, tick + 1e-12);
    ASSERT_GE(total_true - total_meas, -1e-12);
  }
  EXPECT_EQ(enc.ticks_right(), static_cast<std::int64_t>(std::floor(total_true / tick)));
}

TEST(Encoder, NoiseIsSeededAndDeterministic) {
  EncoderConfig c{.ticks_per_rev = 0, .zeta = 0, .noise = 1e-3, .seed = 42};
  EncoderModel a(c, 0.1), b(c, 0.1);
  c.seed = 43;
  EncoderModel d(c, 0.1);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const auto x = a.read(0.01, 0.01), y = b.read(0.01, 0.01), z = d.read(0.01, 0.01);
    EXPECT_EQ(x.right, y.right);
    EXPECT_EQ(x.left, y.left);
    differs |= x.right != z.right;
  }
  EXPECT_TRUE(differs);
}

TEST(Encoder, Validation) {
  EncoderConfig c;
  c.ticks_per_rev = -1;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = {};
  c.noise = -1;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = {};
  c.ticks_per_rev = 2048;
  c.zeta = 1e-4;
  EXPECT_NO_THROW(c.validate());
}

TEST(Theorem2, BoundFormulaAndLinearityInN) {
  // |z| ≤ √2 Ke N ζ / (Kz γ′) · sqrt(Kz² + ωM²)
  const double b = theorem2_bound(1.5, 10, 100, 1e-4, 0.1, 0.5);
  EXPECT_NEAR(b, std::sqrt(2.0) * 1.5 * 100 * 1e-4 / (10 * 0.5) * std::sqrt(100 + 0.01), 1e-15);
  EXPECT_NEAR(theorem2_bound(1.5, 10, 200, 1e-4, 0.1, 0.5), 2 * b, 1e-15);
}

}  // namespace
}  // namespace testbed::control
