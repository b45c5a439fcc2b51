// Tests robot_client/link_latency.*: the minimum age at arrival over the last second.
#include "robot_client/link_latency.h"

#include <gtest/gtest.h>

namespace testbed::robot {
namespace {

TEST(LinkLatency, ZeroBeforeTheFirstSample) {
  const LinkLatency l;
  EXPECT_EQ(l.value(), 0.0);
}

TEST(LinkLatency, TheYoungestArrivalOfTheLastSecond) {
  LinkLatency l;
  l.arrived(10.00, 0.7);
  EXPECT_DOUBLE_EQ(l.value(), 0.7);
  l.arrived(10.05, 0.5);
  l.arrived(10.32, 0.9);
  EXPECT_DOUBLE_EQ(l.value(), 0.5);
  // 0.5 s later than the 0.5: still within the second.
  l.arrived(10.99, 0.8);
  EXPECT_DOUBLE_EQ(l.value(), 0.5);
  // The 0.7 and 0.5 leave the window; the 0.9 of t = 10.32 and 0.8 of t = 10.99 stay.
  l.arrived(11.25, 1.0);
  EXPECT_DOUBLE_EQ(l.value(), 0.8);
  l.arrived(12.4, 1.1);  // everything else is older than a second
  EXPECT_DOUBLE_EQ(l.value(), 1.1);
}

TEST(LinkLatency, KeptWhileNothingArrivesAndNegativeAgesCount) {
  LinkLatency l;
  l.arrived(3.0, 0.2);
  EXPECT_DOUBLE_EQ(l.value(), 0.2);  // a silent stream keeps the last estimate
  l.arrived(30.0, -0.05);            // a clock a little ahead of the sender's
  EXPECT_DOUBLE_EQ(l.value(), -0.05);
  l.reset();
  EXPECT_EQ(l.value(), 0.0);
}

}  // namespace
}  // namespace testbed::robot
