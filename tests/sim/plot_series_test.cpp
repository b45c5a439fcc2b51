// Tests of sim/plot_series.*: a plot's series decimated to a bounded size (issue 12.14).
#include "sim/plot_series.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace testbed::sim {
namespace {

// Pose i of a test series: t = i / 100 s, on a circle, |e| decaying.
PlotPose pose(std::size_t i) {
  const double t = static_cast<double>(i) / 100;
  return {t, std::cos(0.3 * t), std::sin(0.3 * t), 0.3 * t, std::exp(-0.1 * t)};
}

std::size_t index_of(const PlotPose& p) { return static_cast<std::size_t>(std::lround(p.t * 100)); }

TEST(PlotSeries, KeepsEveryPoseWhileTheyFit) {
  PlotSeries s(100);
  for (std::size_t i = 0; i < 100; ++i) s.add(pose(i));
  const std::vector<PlotPose> p = s.poses();
  ASSERT_EQ(p.size(), 100u);
  EXPECT_EQ(s.stride(), 1u);
  for (std::size_t i = 0; i < p.size(); ++i) EXPECT_EQ(index_of(p[i]), i);
}

TEST(PlotSeries, StaysBoundedWhateverTheLength) {
  PlotSeries s(64);
  std::size_t most = 0;
  for (std::size_t i = 0; i < 1'000'000; ++i) {
    s.add(pose(i));
    most = std::max(most, s.held());
  }
  EXPECT_LE(most, 64u + 7u);  // stride-kept, six extremes, the newest
  EXPECT_EQ(s.seen(), 1'000'000u);
  EXPECT_EQ(s.stride(), 1u << 14);  // the least power of 2 with 63 s >= 999 999
  const std::vector<PlotPose> p = s.poses();
  EXPECT_GE(p.size(), 32u);
  EXPECT_LE(p.size(), 64u + 7u);
  EXPECT_EQ(index_of(p.front()), 0u);
  EXPECT_EQ(index_of(p.back()), 999'999u);  // the newest, off the stride
  for (std::size_t k = 1; k < p.size(); ++k) EXPECT_LT(p[k - 1].t, p[k].t) << k;
  // Besides the extremes and the newest, only multiples of the stride.
  std::size_t on_stride = 0;
  for (const PlotPose& q : p) on_stride += index_of(q) % s.stride() == 0;
  EXPECT_GE(on_stride, p.size() - 7);
}

TEST(PlotSeries, KeepsTheExtremesOffTheStride) {
  PlotSeries s(8);
  for (std::size_t i = 0; i < 1000; ++i) {
    PlotPose q = pose(i);
    q.x = i == 333 ? 50 : i == 777 ? -50 : 0;  // odd indices: never on a stride ≥ 2
    q.y = i == 501 ? 20 : i == 999 ? -20 : 0;
    q.error = i == 123 ? 1e-9 : i == 877 ? 1e3 : i == 5 ? 0.0 : 1;  // 0: not an extreme
    q.x = i == 601 ? NAN : q.x;                                     // not finite: ignored
    s.add(q);
  }
  ASSERT_GT(s.stride(), 1u);
  std::vector<std::size_t> kept;
  for (const PlotPose& q : s.poses()) kept.push_back(index_of(q));
  for (std::size_t i : {333u, 777u, 501u, 999u, 123u, 877u})
    EXPECT_NE(std::find(kept.begin(), kept.end(), i), kept.end()) << i;
  EXPECT_EQ(std::find(kept.begin(), kept.end(), 601u), kept.end());
}

TEST(PlotSeries, KeepsTheFirstPoseAtOrAfterEachPin) {
  PlotSeries s(8, {0.0, 3.331, 6.662, 9.99});
  for (std::size_t i = 0; i < 1000; ++i) s.add(pose(i));
  std::vector<std::size_t> kept;
  for (const PlotPose& q : s.poses()) kept.push_back(index_of(q));
  for (std::size_t i : {0u, 334u, 667u, 999u})
    EXPECT_NE(std::find(kept.begin(), kept.end(), i), kept.end()) << i;
}

TEST(PlotSeries, CapacityKeepsThePapersScenariosWholeAndBoundsTheTotal) {
  EXPECT_GE(plot_series_capacity(4), 30'001u);  // lemniscate_wedge, experiment_lemniscate
  EXPECT_GE(plot_series_capacity(256), 4096u);
  for (std::size_t agents : {1u, 4u, 50u, 256u})
    EXPECT_LE((agents + 1) * plot_series_capacity(agents), std::size_t{1} << 21) << agents;
}

}  // namespace
}  // namespace testbed::sim
