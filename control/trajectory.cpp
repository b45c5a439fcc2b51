#include "control/trajectory.h"

#include <cmath>

#include "control/jet.h"

namespace testbed::control {
namespace {

using J4 = Jet<4>;

ReferenceSample from_jets(double t, const J4& x, const J4& y) {
  ReferenceSample s;
  s.t = t;
  s.p = {x.derivative(0), y.derivative(0)};
  s.dp = {x.derivative(1), y.derivative(1)};
  s.ddp = {x.derivative(2), y.derivative(2)};
  s.d3p = {x.derivative(3), y.derivative(3)};
  s.d4p = {x.derivative(4), y.derivative(4)};
  return s;
}

}  // namespace

CircleTrajectory::CircleTrajectory(double speed, double turn_rate, double x0, double y0,
                                   double theta0)
    : v_(speed), w_(turn_rate), x0_(x0), y0_(y0), th0_(theta0) {}

ReferenceSample CircleTrajectory::sample(double t) const {
  if (w_ == 0.0) return LineTrajectory(v_, x0_, y0_, th0_).sample(t);
  // θd = θ0 + ωt; each derivative of the velocity V(cos θd, sin θd) turns it by 90° and
  // scales it by ω.
  const double th = th0_ + w_ * t, c = std::cos(th), sn = std::sin(th);
  const Eigen::Vector2d tangent(c, sn), normal(-sn, c);
  ReferenceSample r;
  r.t = t;
  // Position without the cancellation of sin θ − sin θ0 for small ω:
  // sin θ − sin θ0 = 2 cos(θ0 + ωt/2) sin(ωt/2), and likewise for cos.
  const double half = w_ * t / 2, mid = th0_ + half, chord = 2 * v_ * std::sin(half) / w_;
  r.p = {x0_ + chord * std::cos(mid), y0_ + chord * std::sin(mid)};
  r.dp = v_ * tangent;
  r.ddp = v_ * w_ * normal;
  r.d3p = -v_ * w_ * w_ * tangent;
  r.d4p = -v_ * w_ * w_ * w_ * normal;
  return r;
}

LineTrajectory::LineTrajectory(double speed, double x0, double y0, double theta0)
    : v_(speed), x0_(x0), y0_(y0), th0_(theta0) {}

ReferenceSample LineTrajectory::sample(double t) const {
  ReferenceSample s;
  s.t = t;
  const Eigen::Vector2d d(std::cos(th0_), std::sin(th0_));
  s.p = Eigen::Vector2d(x0_, y0_) + v_ * t * d;
  s.dp = v_ * d;
  return s;
}

LemniscateTrajectory::LemniscateTrajectory(double a, double c) : a_(a), c_(c) {}

ReferenceSample LemniscateTrajectory::sample(double t) const {
  J4 s, c;
  sincos(c_ * J4::variable(t), s, c);
  const J4 den = 1.0 + s * s;
  const J4 x = a_ * c / den;
  const J4 y = a_ * (s * c) / den;
  return from_jets(t, x, y);
}

CornerTrajectory::CornerTrajectory(Eigen::Vector2d corner, double in_heading, double out_heading,
                                   double t_corner, double k)
    : c0_(corner),
      d1_(std::cos(in_heading), std::sin(in_heading)),
      d2_(std::cos(out_heading), std::sin(out_heading)),
      tc_(t_corner),
      k_(k) {}

ReferenceSample CornerTrajectory::sample(double t) const {
  // s(τ) = k τ⁴ with τ = t − tc; before the corner the path is c0 − s(tc − t) d1.
  const J4 tau = J4::variable(t) - tc_;
  const J4 tau2 = tau * tau;
  const J4 s4 = k_ * (tau2 * tau2);
  const Eigen::Vector2d& d = t < tc_ ? d1_ : d2_;
  const double sign = t < tc_ ? -1.0 : 1.0;
  const J4 x = c0_.x() + sign * d.x() * s4;
  const J4 y = c0_.y() + sign * d.y() * s4;
  return from_jets(t, x, y);
}

}  // namespace testbed::control
