// Tests server/divergence.*: a robot whose reported |e| is above the bound and growing, or is
// not finite, diverges, once per experiment (issue 12.4); one above it whose |e| falls does not.
#include "server/divergence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <optional>

namespace testbed::server {
namespace {

TEST(DivergenceMonitor, ErrorsUpToTheBoundAreNotDivergence) {
  DivergenceMonitor m(5.0);
  for (int k = 0; k < 100; ++k) EXPECT_FALSE(m.note("a1", k * 0.05, 3.0, 4.0)) << k;  // |e| = 5
  EXPECT_FALSE(m.tripped());
}

TEST(DivergenceMonitor, GrowthAboveTheBoundIsDivergenceOnce) {
  DivergenceMonitor m(5.0);
  // A chain's tail growing geometrically, as it did live (docs/control.md, Finding 5).
  double e = 0.01;
  std::optional<Divergence> d;
  int k = 0;
  for (; k < 200 && !d; ++k, e *= 1.3) d = m.note("a38", k * 0.05, e, 0.0);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->agent, "a38");
  EXPECT_GT(d->error, 5.0 * 1.3);  // the first report above the bound, then 30 % more
  EXPECT_LT(d->error, 5.0 * 1.3 * 1.3);
  EXPECT_NEAR(d->t, (k - 1) * 0.05, 1e-12);
  EXPECT_TRUE(m.tripped());
  EXPECT_FALSE(m.note("a39", 10.0, 1e9, 0.0));  // the experiment ends once
}

TEST(DivergenceMonitor, ARobotAboveTheBoundWhoseErrorFallsIsNotDiverging) {
  // Back from a 20 s outage: its slot 10 m on, |e| decaying as e^{−1.5 t}, noise of 5 %.
  DivergenceMonitor m(5.0);
  for (int k = 0; k < 100; ++k) {
    const double e = 10.0 * std::exp(-1.5 * k * 0.05) * (k % 2 ? 1.05 : 1.0);
    EXPECT_FALSE(m.note("a1", k * 0.05, e, 0.0)) << k;
  }
  // Below the bound and above it again: counted afresh, growth from there.
  EXPECT_FALSE(m.note("a1", 6.0, 6.0, 0.0));
  EXPECT_FALSE(m.note("a1", 6.05, 6.5, 0.0));
  EXPECT_TRUE(m.note("a1", 6.1, 6.7, 0.0));
}

TEST(DivergenceMonitor, ANonFiniteErrorIsDivergence) {
  DivergenceMonitor m(5.0);
  const auto d = m.note("a2", 1.5, std::numeric_limits<double>::quiet_NaN(), 0.0);
  ASSERT_TRUE(d);
  EXPECT_TRUE(std::isinf(d->error));
  DivergenceMonitor n(5.0);
  EXPECT_TRUE(n.note("a2", 1.5, 0.0, -std::numeric_limits<double>::infinity()));
}

TEST(DivergenceMonitor, TheBoundIsTheScenarios) {
  DivergenceMonitor tight(0.1);
  EXPECT_FALSE(tight.note("a1", 0, 0.0, 0.11));
  EXPECT_TRUE(tight.note("a1", 0.05, 0.0, 0.13));
  EXPECT_EQ(tight.bound(), 0.1);
  DivergenceMonitor loose(100);
  EXPECT_FALSE(loose.note("a1", 0, 60.0, 80.0));
}

}  // namespace
}  // namespace testbed::server
