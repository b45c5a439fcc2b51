#include "control/trajectory.h"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

// Global allocation counter: counts operator new while g_counting is set. The replacements
// are noinline so that g++ does not see free() meet a new-expression (-Wmismatched-new-delete).
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace

[[gnu::noinline]] void* operator new(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace testbed::control {
namespace {

using Eigen::Vector2d;
using Member = Vector2d ReferenceSample::*;
constexpr std::array<Member, 5> kOrder = {&ReferenceSample::p, &ReferenceSample::dp,
                                          &ReferenceSample::ddp, &ReferenceSample::d3p,
                                          &ReferenceSample::d4p};
constexpr double kPi = std::numbers::pi;

double heading(const Vector2d& v) { return std::atan2(v.y(), v.x()); }
double wrap(double a) { return std::remainder(a, 2 * kPi); }
double before(double t) { return std::nextafter(t, -std::numeric_limits<double>::infinity()); }
double after(double t) { return std::nextafter(t, std::numeric_limits<double>::infinity()); }

// Derivative k against the central difference of derivative k − 1 (h = 1e-5).
void expect_matches_finite_differences(const Trajectory& traj, const std::vector<double>& times) {
  constexpr double h = 1e-5;
  for (double t : times) {
    const ReferenceSample s = traj.sample(t), lo = traj.sample(t - h), hi = traj.sample(t + h);
    for (std::size_t k = 1; k <= 4; ++k) {
      const Vector2d fd = (hi.*kOrder[k - 1] - lo.*kOrder[k - 1]) / (2 * h);
      const Vector2d an = s.*kOrder[k];
      EXPECT_LE((fd - an).norm(), 1e-5 * (1 + an.norm()))
          << "t = " << t << ", derivative " << k << ": analytic " << an.transpose()
          << ", finite difference " << fd.transpose();
    }
  }
}

// Derivatives 0..max_order of a and b agree to a tolerance relative to their size.
void expect_same_derivatives(const ReferenceSample& a, const ReferenceSample& b,
                             std::size_t max_order, double rel) {
  for (std::size_t k = 0; k <= max_order; ++k) {
    const Vector2d &u = a.*kOrder[k], &v = b.*kOrder[k];
    EXPECT_LE((u - v).norm(), rel * (1 + u.norm()))
        << "derivative " << k << " at t = " << a.t << " / " << b.t << ": " << u.transpose()
        << " vs " << v.transpose();
  }
}

const std::vector<Waypoint> kPoints = {{0, 0, 0},   {2, 1, 0.5}, {3.5, 2, 2},
                                       {6, 0.5, 3}, {7, -1, 1},  {10, 0, 0}};

std::string error_of(const std::vector<Waypoint>& pts) {
  try {
    validate_waypoints(pts);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

// ---- finite-difference checks of every trajectory ----------------------------------

TEST(TrajectoryDerivatives, Circle) {
  expect_matches_finite_differences(CircleTrajectory(0.5, 0.1, 0, 0, 0), {0, 1, 7.3, 40});
  expect_matches_finite_differences(CircleTrajectory(1.2, -0.8, 1, -2, 2.0), {0, 0.5, 3, 11});
  expect_matches_finite_differences(CircleTrajectory(0.5, 0.0, 1, 2, 0.3), {0, 2, 9});
}

TEST(TrajectoryDerivatives, Line) {
  expect_matches_finite_differences(LineTrajectory(0.7, -1, 3, -2.2), {0, 1.5, 20});
}

TEST(TrajectoryDerivatives, Lemniscate) {
  expect_matches_finite_differences(LemniscateTrajectory(10, 0.1), {0, 3, 15.7, 31.4, 50});
  expect_matches_finite_differences(LemniscateTrajectory(2.4, 0.7), {0, 1.1, 2.2, 4.5, 9});
}

TEST(TrajectoryDerivatives, Corner) {
  expect_matches_finite_differences(CornerTrajectory({0, 0}, 0, kPi / 2, 4, 1.0 / 64),
                                    {0, 2, 3.9, 4.1, 6, 9});
  expect_matches_finite_differences(CornerTrajectory({1, -2}, 2.5, -1.0, 1, 0.3), {0, 0.5, 1.5, 3});
}

TEST(TrajectoryDerivatives, Waypoint) {
  expect_matches_finite_differences(WaypointTrajectory(kPoints),
                                    {-1, 0, 0.5, 1.9, 2.7, 5, 6.5, 8, 10, 11.5});
}

// ---- circle, lemniscate, corner ---------------------------------------------------

TEST(CircleTrajectory, ConstantSpeedAndCurvature) {
  for (double w : {0.1, -0.3, 0.0}) {
    const CircleTrajectory c(0.5, w, 0, 0, 0);
    for (double t : {0.0, 1.0, 4.2, 33.0}) {
      const ReferenceSample s = c.sample(t);
      const double speed = s.dp.norm();
      const double kappa = (s.dp.x() * s.ddp.y() - s.dp.y() * s.ddp.x()) / (speed * speed * speed);
      EXPECT_NEAR(speed, 0.5, 1e-12) << "w = " << w << ", t = " << t;
      EXPECT_NEAR(kappa, w / 0.5, 1e-12) << "w = " << w << ", t = " << t;
    }
  }
}

TEST(CircleTrajectory, StartsAtStartPoseWithHeading) {
  const ReferenceSample s = CircleTrajectory(0.4, 0.2, 1.5, -0.5, 0.7).sample(0);
  EXPECT_NEAR((s.p - Vector2d(1.5, -0.5)).norm(), 0, 1e-12);
  EXPECT_NEAR(wrap(heading(s.dp) - 0.7), 0, 1e-12);
}

TEST(LemniscateTrajectory, StartsAtAHeadingNorth) {
  const ReferenceSample s = LemniscateTrajectory(10, 0.1).sample(0);
  EXPECT_NEAR((s.p - Vector2d(10, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR(wrap(heading(s.dp) - kPi / 2), 0, 1e-12);
}

TEST(CornerTrajectory, AtCornerAtRest) {
  const CornerTrajectory c({0.5, -1}, 0.3, 2.0, 4, 1.0 / 64);
  const ReferenceSample s = c.sample(4);
  EXPECT_EQ(s.p, Vector2d(0.5, -1));
  EXPECT_EQ(s.dp, Vector2d::Zero());
  EXPECT_EQ(s.ddp, Vector2d::Zero());
  EXPECT_EQ(s.d3p, Vector2d::Zero());
  // Paper-like case: at t = 0 the reference is at (−4, 0).
  const ReferenceSample s0 = CornerTrajectory({0, 0}, 0, kPi / 2, 4, 1.0 / 64).sample(0);
  EXPECT_NEAR((s0.p - Vector2d(-4, 0)).norm(), 0, 1e-12);
}

TEST(CornerTrajectory, DerivativesOneToThreeContinuousAcrossCorner) {
  const double k = 0.25, tc = 3;
  const Vector2d d1(std::cos(0.3), std::sin(0.3)), d2(std::cos(2.0), std::sin(2.0));
  const CornerTrajectory c({0.5, -1}, 0.3, 2.0, tc, k);
  const ReferenceSample left = c.sample(before(tc)), right = c.sample(tc);
  for (std::size_t j = 0; j <= 3; ++j)
    EXPECT_LE((left.*kOrder[j] - right.*kOrder[j]).norm(), 1e-12) << "derivative " << j;
  // The fourth derivative jumps from −24 k d1 to +24 k d2 (the heading jump).
  EXPECT_NEAR((left.d4p + 24 * k * d1).norm(), 0, 1e-12);
  EXPECT_NEAR((right.d4p - 24 * k * d2).norm(), 0, 1e-12);
}

TEST(CornerTrajectory, HeadingInBeforeOutAfter) {
  const CornerTrajectory c({0, 0}, 0.3, 2.0, 4, 1.0 / 64);
  for (double t : {0.0, 2.0, 3.99}) EXPECT_NEAR(wrap(heading(c.sample(t).dp) - 0.3), 0, 1e-9);
  for (double t : {4.01, 5.0, 9.0}) EXPECT_NEAR(wrap(heading(c.sample(t).dp) - 2.0), 0, 1e-9);
}

// ---- waypoint spline --------------------------------------------------------------

TEST(WaypointTrajectory, PassesThroughEveryWaypoint) {
  const WaypointTrajectory w(kPoints);
  for (const Waypoint& p : kPoints)
    EXPECT_NEAR((w.sample(p.t).p - Vector2d(p.x, p.y)).norm(), 0, 1e-12) << "t = " << p.t;
}

TEST(WaypointTrajectory, C4AtInteriorKnots) {
  const WaypointTrajectory w(kPoints);
  for (std::size_t i = 1; i + 1 < kPoints.size(); ++i)
    expect_same_derivatives(w.sample(before(kPoints[i].t)), w.sample(kPoints[i].t), 4, 1e-9);
}

TEST(WaypointTrajectory, NaturalEndConditions) {
  const WaypointTrajectory w(kPoints);
  for (double t : {kPoints.front().t, kPoints.back().t}) {
    const ReferenceSample s = w.sample(t);
    EXPECT_NEAR(s.d3p.norm(), 0, 1e-10) << "t = " << t;
    EXPECT_NEAR(s.d4p.norm(), 0, 1e-10) << "t = " << t;
  }
}

TEST(WaypointTrajectory, ExtendsEndPiecesOutsideTheRange) {
  const WaypointTrajectory w(kPoints);
  expect_same_derivatives(w.sample(before(0)), w.sample(0), 4, 1e-12);
  expect_same_derivatives(w.sample(after(10)), w.sample(10), 4, 1e-12);
  EXPECT_GT((w.sample(-2).p - w.sample(0).p).norm(), 0.1);  // keeps moving, not clamped
  EXPECT_GT((w.sample(12).p - w.sample(10).p).norm(), 0.1);
}

TEST(WaypointTrajectory, TwoPointsIsStraightLineAtConstantSpeed) {
  const WaypointTrajectory w(std::vector<Waypoint>{{1, 0, 0}, {3, 2, -1}});
  for (double t : {0.0, 1.0, 1.7, 3.0, 5.0}) {
    const ReferenceSample s = w.sample(t);
    EXPECT_NEAR((s.p - (t - 1) / 2 * Vector2d(2, -1)).norm(), 0, 1e-12) << "t = " << t;
    EXPECT_NEAR((s.dp - Vector2d(1, -0.5)).norm(), 0, 1e-12);
    EXPECT_EQ(s.ddp, Vector2d::Zero());
    EXPECT_EQ(s.d3p, Vector2d::Zero());
    EXPECT_EQ(s.d4p, Vector2d::Zero());
  }
}

// Through 3 points the natural quintic is the interpolating quadratic (p‴ ≡ 0 fits all).
TEST(WaypointTrajectory, ThreePointsIsInterpolatingQuadratic) {
  const WaypointTrajectory w(std::vector<Waypoint>{{0, 0, 1}, {1, 1, 0}, {3, 0, 4}});
  for (double t : {-1.0, 0.0, 0.4, 1.0, 2.2, 3.0, 4.0}) {  // x = 1.5t − 0.5t², y = (t − 1)²
    const ReferenceSample s = w.sample(t);
    EXPECT_NEAR(s.p.x(), 1.5 * t - 0.5 * t * t, 1e-12) << "t = " << t;
    EXPECT_NEAR(s.p.y(), (t - 1) * (t - 1), 1e-12) << "t = " << t;
    EXPECT_NEAR((s.ddp - Vector2d(-1, 2)).norm(), 0, 1e-12);
    EXPECT_NEAR(s.d3p.norm(), 0, 1e-12);
  }
}

TEST(WaypointTrajectory, ReproducesQuadraticDataExactly) {
  std::vector<Waypoint> pts;
  for (double t : {0.0, 0.3, 1.0, 1.2, 2.5, 4.0, 4.1, 6.0})
    pts.push_back({t, 0.3 * t * t - t + 2, -0.1 * t * t + 0.5 * t});
  const WaypointTrajectory w(pts);
  for (double t : {0.1, 1.1, 3.3, 5.9}) {
    const ReferenceSample s = w.sample(t);
    EXPECT_NEAR(s.p.x(), 0.3 * t * t - t + 2, 1e-10) << "t = " << t;
    EXPECT_NEAR(s.p.y(), -0.1 * t * t + 0.5 * t, 1e-10) << "t = " << t;
    EXPECT_NEAR((s.dp - Vector2d(0.6 * t - 1, -0.2 * t + 0.5)).norm(), 0, 1e-9);
  }
}

TEST(WaypointTrajectory, ThousandsOfIrregularPoints) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> dt(0.05, 0.5), v(-3, 3);
  std::vector<Waypoint> pts;
  double t = 0;
  for (int i = 0; i < 3000; ++i, t += dt(rng)) pts.push_back({t, v(rng), v(rng)});
  const WaypointTrajectory w(pts);
  for (std::size_t i = 0; i < pts.size(); i += 37) {
    EXPECT_NEAR((w.sample(pts[i].t).p - Vector2d(pts[i].x, pts[i].y)).norm(), 0, 1e-12);
    if (i > 0) expect_same_derivatives(w.sample(before(pts[i].t)), w.sample(pts[i].t), 4, 1e-8);
  }
  EXPECT_NEAR(w.sample(pts.back().t).d4p.norm(), 0, 1e-6);
}

TEST(WaypointTrajectory, ValidationMessages) {
  EXPECT_EQ(error_of({}), "points: need at least 2 waypoints (got 0)");
  EXPECT_EQ(error_of({{0, 1, 1}}), "points: need at least 2 waypoints (got 1)");
  EXPECT_EQ(error_of({{0, 0, 0}, {1, 0, 0}, {2, 1, 1}, {2, 3, 3}}),
            "points[3]: time must be greater than the previous one (got 2 after 2)");
  EXPECT_EQ(error_of({{0, 0, 0}, {1.5, 0, 0}, {0.25, 1, 1}}),
            "points[2]: time must be greater than the previous one (got 0.25 after 1.5)");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(error_of({{0, 0, 0}, {1, nan, 0}}), "points[1]: values must be finite");
  EXPECT_EQ(error_of({{inf, 0, 0}, {1, 0, 0}}), "points[0]: values must be finite");
  EXPECT_EQ(error_of({{0, 0, 0}, {1, 0, -inf}}), "points[1]: values must be finite");
  EXPECT_EQ(error_of(kPoints), "(no error)");
  EXPECT_THROW(WaypointTrajectory(std::vector<Waypoint>{{1, 0, 0}, {1, 1, 1}}),
               std::invalid_argument);
}

// ---- no allocation on the hot path ------------------------------------------------

TEST(AllocationCounter, CountsOperatorNew) {
  const long before_count = g_allocations.load();
  g_counting = true;
  void* volatile p = ::operator new(16);
  g_counting = false;
  ::operator delete(p);
  EXPECT_EQ(g_allocations.load() - before_count, 1);
}

TEST(TrajectorySample, DoesNotAllocate) {
  const CircleTrajectory circle(0.5, 0.1, 0, 0, 0);
  const CircleTrajectory straight(0.5, 0.0, 0, 0, 0);
  const LineTrajectory line(0.5, 0, 0, 0);
  const LemniscateTrajectory lemniscate(10, 0.1);
  const CornerTrajectory corner({0, 0}, 0, kPi / 2, 4, 1.0 / 64);
  const WaypointTrajectory waypoints(kPoints);
  const std::vector<const Trajectory*> all = {&circle,     &straight, &line,
                                              &lemniscate, &corner,   &waypoints};
  double sink = 0;
  const long before_count = g_allocations.load();
  g_counting = true;
  for (const Trajectory* traj : all)
    for (double t = -1; t < 12; t += 0.37) sink += traj->sample(t).d4p.x();
  g_counting = false;
  EXPECT_EQ(g_allocations.load() - before_count, 0);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace testbed::control
