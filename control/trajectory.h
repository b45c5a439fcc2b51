// Reference trajectories pd(t) of a virtual leader, with analytic derivatives.
//
// Frame: the world frame {U} (REP-103: x forward/east, y left/north, angles
// counter-clockwise, radians). Time t in seconds of experiment time.
// Every trajectory returns pd and its derivatives up to the fourth, computed
// exactly (closed form through Taylor jets; never finite differences). The first
// two feed the control law; the third and fourth feed the optional L̇Y, L̈Y terms.
#pragma once

#include <Eigen/Core>
#include <array>
#include <span>
#include <vector>

namespace testbed::control {

struct ReferenceSample {
  double t = 0;                                   // experiment time [s]
  Eigen::Vector2d p = Eigen::Vector2d::Zero();    // pd [m]
  Eigen::Vector2d dp = Eigen::Vector2d::Zero();   // ṗd [m/s]
  Eigen::Vector2d ddp = Eigen::Vector2d::Zero();  // p̈d [m/s²]
  Eigen::Vector2d d3p = Eigen::Vector2d::Zero();  // third derivative [m/s³]
  Eigen::Vector2d d4p = Eigen::Vector2d::Zero();  // fourth derivative [m/s⁴]
};

class Trajectory {
 public:
  virtual ~Trajectory() = default;
  // Sample at experiment time t. Defined for every t >= 0. Does not allocate.
  virtual ReferenceSample sample(double t) const = 0;
};

// Circle (spec eq. 18): ẋ = V cos θd, ẏ = V sin θd, θ̇d = ω, from start pose
// (x0, y0, θ0). ω = 0 gives a straight line.
class CircleTrajectory final : public Trajectory {
 public:
  CircleTrajectory(double speed, double turn_rate, double x0, double y0, double theta0);
  ReferenceSample sample(double t) const override;

 private:
  double v_, w_, x0_, y0_, th0_;
};

// Straight line at constant speed V from (x0, y0) along heading θ0.
class LineTrajectory final : public Trajectory {
 public:
  LineTrajectory(double speed, double x0, double y0, double theta0);
  ReferenceSample sample(double t) const override;

 private:
  double v_, x0_, y0_, th0_;
};

// Lemniscate of Bernoulli (spec eq. 19):
//   xd = a cos(ct) / (1 + sin²(ct)),  yd = a sin(ct) cos(ct) / (1 + sin²(ct)).
class LemniscateTrajectory final : public Trajectory {
 public:
  LemniscateTrajectory(double a, double c);
  ReferenceSample sample(double t) const override;

 private:
  double a_, c_;
};

// Non-feasible C³ corner (spec section 4): s(t) = k (t − tc)⁴,
//   pd = c0 − k (tc − t)⁴ d1 for t < tc,   pd = c0 + k (t − tc)⁴ d2 after.
// d1, d2 are unit vectors at in_heading and out_heading [rad].
class CornerTrajectory final : public Trajectory {
 public:
  CornerTrajectory(Eigen::Vector2d corner, double in_heading, double out_heading, double t_corner,
                   double k);
  ReferenceSample sample(double t) const override;

 private:
  Eigen::Vector2d c0_, d1_, d2_;
  double tc_, k_;
};

// One timed waypoint of a user trajectory.
struct Waypoint {
  double t;  // [s]
  double x;  // [m]
  double y;  // [m]
};

// A smooth path through timed waypoints: a quintic interpolating spline in each
// coordinate (C⁴, so in particular C³ as the control law needs), with p‴ = p⁗ = 0
// at both ends ("natural" quintic). Outside [t0, tn] the end pieces are extended.
// Precondition (checked by validate_waypoints): at least 2 points, times strictly
// increasing.
class WaypointTrajectory final : public Trajectory {
 public:
  explicit WaypointTrajectory(std::span<const Waypoint> points);
  ReferenceSample sample(double t) const override;

 private:
  std::vector<double> t_;                       // knot times
  std::vector<std::array<double, 6>> cx_, cy_;  // per-segment coefficients in (t − t_i)
};

// Throws std::invalid_argument naming the problem ("points[3]: time must be greater
// than the previous one") for a list a WaypointTrajectory cannot take.
void validate_waypoints(std::span<const Waypoint> points);

}  // namespace testbed::control
