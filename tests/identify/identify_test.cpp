// The identification numerics on synthetic data (tests/db/identify_test.cpp: on stored
// runs of the simulator, and testbed-db identify).
#include "identify/identify.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace testbed::identify {
namespace {

// The pure function on synthetic data: NaN samples and samples not running are skipped,
// gaps split windows, and a bad option is refused.
TEST(IdentifyPure, SkipsInvalidSamplesAndGaps) {
  const double m = 10, eta = 4, J = 0.5, gamma = 2, dt = 0.01;
  std::vector<IdentSample> s;
  double v = 0, w = 0;
  for (int k = 0; k < 4000; ++k) {
    const double t = k * dt;
    const IdentSample x{t,
                        v,
                        w,
                        5 * std::sin(0.7 * t) + 3 * std::sin(2.3 * t),
                        std::sin(1.3 * t) + std::cos(3.1 * t),
                        true};
    s.push_back(x);
    // Exact zero-order-hold step.
    const double av = std::exp(-eta / m * dt), aw = std::exp(-gamma / J * dt);
    v = av * v + (1 - av) * x.u1 / eta;
    w = aw * w + (1 - aw) * x.u2 / gamma;
  }
  s[100].v = NAN;
  for (int k = 500; k < 520; ++k) s[static_cast<std::size_t>(k)].valid = false;
  s.erase(s.begin() + 2000, s.begin() + 2050);  // a gap of 0.5 s
  IdentifyOptions o;
  o.hold = InputHold::kZeroOrderHold;
  const Identification id = identify(s, o);
  ASSERT_TRUE(id.ok()) << id.message();
  EXPECT_NEAR(id.linear.inertia.value, m, 1e-3 * m);  // ∫v by the trapezoid: O((η/m Δt)²)
  EXPECT_NEAR(id.linear.friction.value, eta, 1e-3 * eta);
  EXPECT_NEAR(id.angular.inertia.value, J, 1e-3 * J);
  EXPECT_NEAR(id.angular.friction.value, gamma, 1e-3 * gamma);
  EXPECT_EQ(id.samples, 3950);
  o.window = 0;
  EXPECT_THROW(identify(s, o), std::invalid_argument);
  EXPECT_FALSE(identify({}, IdentifyOptions{}).ok());
}

// A robot cruising with a jittery input (a controller acting on noisy speeds): the input
// is not constant, but it excites too little to tell inertia from friction.
TEST(IdentifyPure, JitterAroundSteadyStateIsTooLittleExcitation) {
  const double m = 10, eta = 4, J = 0.5, gamma = 2, dt = 0.01;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<IdentSample> s;
  double v = 2, w = 0.25;  // steady state of u1 = 8 N, u2 = 0.5 N m
  for (int k = 0; k < 6000; ++k) {
    const IdentSample x{k * dt,
                        v + 0.01 * normal(rng),
                        w + 0.04 * normal(rng),
                        8 + 0.05 * normal(rng),
                        0.5 + 0.01 * normal(rng),
                        true};
    s.push_back(x);
    const double av = std::exp(-eta / m * dt), aw = std::exp(-gamma / J * dt);
    v = av * v + (1 - av) * x.u1 / eta;
    w = aw * w + (1 - aw) * x.u2 / gamma;
  }
  IdentifyOptions o;
  o.hold = InputHold::kZeroOrderHold;
  const Identification id = identify(s, o);
  EXPECT_FALSE(id.linear.identified);
  EXPECT_FALSE(id.angular.identified);
  EXPECT_NE(id.message().find("too little excitation to identify m and η"), std::string::npos)
      << id.message();
  EXPECT_NE(id.message().find("nor to identify J and γ"), std::string::npos) << id.message();
  EXPECT_FALSE(id.ok());
}

}  // namespace
}  // namespace testbed::identify
