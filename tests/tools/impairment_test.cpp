// Tests tests/tools/netem/impairment.*: the impairment model of testbed-netem on a seeded
// RNG and a fake clock (the time is passed in): loss fraction, delay bounds and spread,
// duplication, reordering, outage windows, determinism and the option checks.
#include "tests/tools/netem/impairment.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace testbed::netem {
namespace {

constexpr int kN = 20000;

TEST(ImpairmentModel, NoImpairmentDeliversEveryDatagramAtOnce) {
  ImpairmentModel m;
  for (int i = 0; i < 1000; ++i) {
    const Fate f = m.decide(i * 1e-3);
    ASSERT_EQ(f.copies, 1);
    EXPECT_EQ(f.delay[0], 0.0);
  }
  EXPECT_EQ(m.stats().in, 1000u);
  EXPECT_EQ(m.stats().out, 1000u);
  EXPECT_EQ(m.stats().dropped(), 0u);
}

TEST(ImpairmentModel, LossDropsTheGivenFraction) {
  for (const double loss : {0.05, 0.2, 0.5}) {
    ImpairmentModel m({.loss = loss}, 7);
    int dropped = 0;
    for (int i = 0; i < kN; ++i) dropped += m.decide(i * 1e-3).copies == 0;
    // Binomial: 4 standard deviations.
    const double sd = std::sqrt(kN * loss * (1 - loss));
    EXPECT_NEAR(dropped, kN * loss, 4 * sd) << "loss " << loss;
    EXPECT_EQ(m.stats().lost, static_cast<std::uint64_t>(dropped));
    EXPECT_EQ(m.stats().out + m.stats().lost, m.stats().in);
  }
}

TEST(ImpairmentModel, DelayIsUniformWithinDelayPlusMinusJitter) {
  ImpairmentModel m({.delay = 0.040, .jitter = 0.020}, 3);
  std::vector<double> d;
  for (int i = 0; i < kN; ++i) d.push_back(m.decide(i * 1e-3).delay[0]);
  const auto [lo, hi] = std::minmax_element(d.begin(), d.end());
  EXPECT_GE(*lo, 0.020);
  EXPECT_LE(*hi, 0.060);
  EXPECT_LT(*lo, 0.0205);  // the whole range is used
  EXPECT_GT(*hi, 0.0595);
  double mean = 0;
  for (double x : d) mean += x / kN;
  EXPECT_NEAR(mean, 0.040, 0.0005);
  // A uniform distribution: a quarter of the draws in each quarter of the range.
  const auto q = std::count_if(d.begin(), d.end(), [](double x) { return x < 0.030; });
  EXPECT_NEAR(static_cast<double>(q) / kN, 0.25, 0.015);
}

TEST(ImpairmentModel, JitterLargerThanThePacketIntervalReorders) {
  ImpairmentModel m({.delay = 0.040, .jitter = 0.020}, 11);
  int overtaken = 0;
  double prev_out = -1;
  for (int i = 0; i < 1000; ++i) {
    const double t = i * 2e-3;  // a datagram every 2 ms
    const double out = t + m.decide(t).delay[0];
    overtaken += out < prev_out;
    prev_out = out;
  }
  EXPECT_GT(overtaken, 100);
}

TEST(ImpairmentModel, ReorderHoldsDatagramsBackSoThatLaterOnesOvertake) {
  ImpairmentModel m({.delay = 0.001, .reorder = 0.1, .reorder_gap = 0.010}, 5);
  std::vector<double> out;
  for (int i = 0; i < kN; ++i) {
    const double t = i * 1e-3;
    const Fate f = m.decide(t);
    ASSERT_EQ(f.copies, 1);
    EXPECT_TRUE(f.delay[0] == 0.001 || f.delay[0] == 0.011) << f.delay[0];
    out.push_back(t + f.delay[0]);
  }
  EXPECT_NEAR(static_cast<double>(m.stats().reordered) / kN, 0.1, 0.01);
  // Each held-back datagram is overtaken by the ones sent in the next 10 ms.
  int overtaken = 0;
  for (std::size_t i = 1; i < out.size(); ++i) overtaken += out[i] < out[i - 1];
  EXPECT_GT(overtaken, kN / 20);
}

TEST(ImpairmentModel, DuplicateSendsASecondCopyWithItsOwnDelay) {
  ImpairmentModel m({.delay = 0.030, .jitter = 0.010, .duplicate = 0.25}, 9);
  int twice = 0, different = 0;
  for (int i = 0; i < kN; ++i) {
    const Fate f = m.decide(i * 1e-3);
    if (f.copies == 2) {
      ++twice;
      different += f.delay[0] != f.delay[1];
      EXPECT_GE(f.delay[1], 0.020);
      EXPECT_LE(f.delay[1], 0.040);
    }
  }
  EXPECT_NEAR(static_cast<double>(twice) / kN, 0.25, 0.015);
  EXPECT_EQ(different, twice);
  EXPECT_EQ(m.stats().duplicated, static_cast<std::uint64_t>(twice));
  EXPECT_EQ(m.stats().out, static_cast<std::uint64_t>(kN + twice));
}

TEST(ImpairmentModel, OutageDropsEverythingInItsWindowOnly) {
  ImpairmentModel m({}, 1);
  m.add_outage({2.0, 0.5});
  EXPECT_EQ(m.decide(1.999).copies, 1);
  EXPECT_EQ(m.decide(2.0).copies, 0);
  EXPECT_EQ(m.decide(2.25).copies, 0);
  EXPECT_EQ(m.decide(2.4999).copies, 0);
  EXPECT_EQ(m.decide(2.5).copies, 1);
  EXPECT_EQ(m.stats().outage, 3u);
  EXPECT_EQ(m.stats().lost, 0u);
  // Outages added later (at run time) and overlapping ones.
  m.add_outage({10.0, 1.0});
  m.add_outage({10.5, 1.0});
  EXPECT_TRUE(m.in_outage(10.0));
  EXPECT_TRUE(m.in_outage(11.2));
  EXPECT_FALSE(m.in_outage(11.5));
  EXPECT_FALSE(m.in_outage(9.99));
}

TEST(ImpairmentModel, TheSameSeedGivesTheSameFates) {
  const Impairment imp{
      .loss = 0.2, .delay = 0.04, .jitter = 0.02, .duplicate = 0.05, .reorder = 0.05};
  ImpairmentModel a(imp, 42), b(imp, 42), c(imp, 43);
  int differs = 0;
  for (int i = 0; i < 1000; ++i) {
    const Fate fa = a.decide(i * 1e-3), fb = b.decide(i * 1e-3), fc = c.decide(i * 1e-3);
    ASSERT_EQ(fa.copies, fb.copies);
    for (int k = 0; k < fa.copies; ++k) ASSERT_EQ(fa.delay[k], fb.delay[k]);
    differs += fa.copies != fc.copies || (fa.copies && fa.delay[0] != fc.delay[0]);
  }
  EXPECT_GT(differs, 100);
}

TEST(ImpairmentModel, LossDoesNotShiftTheDelaysOfTheOthers) {
  // Every draw is made whatever the outcome: the delivered datagrams of a lossy run have
  // the delays the same datagrams get without loss.
  ImpairmentModel clean({.delay = 0.04, .jitter = 0.02}, 8),
      lossy({.loss = 0.3, .delay = 0.04, .jitter = 0.02}, 8);
  for (int i = 0; i < 1000; ++i) {
    const Fate c = clean.decide(i * 1e-3), l = lossy.decide(i * 1e-3);
    if (l.copies) {
      ASSERT_EQ(l.delay[0], c.delay[0]) << i;
    }
  }
}

TEST(Impairment, ValidateNamesTheBadField) {
  auto message = [](Impairment imp) -> std::string {
    try {
      imp.validate();
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(message({}), "");
  EXPECT_NE(message({.loss = 1.5}).find("loss"), std::string::npos);
  EXPECT_NE(message({.duplicate = -0.1}).find("duplicate"), std::string::npos);
  EXPECT_NE(message({.reorder = 2}).find("reorder"), std::string::npos);
  EXPECT_NE(message({.delay = -0.01}).find("delay"), std::string::npos);
  EXPECT_NE(message({.delay = 0.01, .jitter = 0.02}).find("jitter"), std::string::npos);
  EXPECT_THROW(ImpairmentModel({.loss = -1}), std::invalid_argument);
}

TEST(ParseOutage, StartAndDurationInSeconds) {
  const Outage o = parse_outage("5:2.5");
  EXPECT_EQ(o.start, 5.0);
  EXPECT_EQ(o.duration, 2.5);
  EXPECT_TRUE(o.covers(5.0));
  EXPECT_FALSE(o.covers(7.5));
  for (const char* bad : {"5", "5:", ":2", "a:2", "5:0", "-1:2", "5:2x", "5:-1"})
    EXPECT_THROW(parse_outage(bad), std::invalid_argument) << bad;
}

}  // namespace
}  // namespace testbed::netem
