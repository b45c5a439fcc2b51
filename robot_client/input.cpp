#include "robot_client/input.h"

#include <cmath>

namespace testbed::robot {
namespace {

Eigen::Vector2d vec(const std::array<double, 2>& a) { return {a[0], a[1]}; }

control::LeaderInfo from_reference(const protocol::Reference& r, double t) {
  const double d = t - r.t;
  if (d == 0.0) {
    control::LeaderInfo li;
    li.p = vec(r.p), li.dp = vec(r.dp), li.ddp = vec(r.ddp);
    li.vd = r.vd, li.omegad = r.omegad, li.vd_dot = r.vd_dot, li.omegad_dot = r.omegad_dot;
    li.vd_ddot = r.vd_ddot, li.omegad_ddot = r.omegad_ddot;
    return li;
  }
  control::ReferenceSample s;
  s.t = t;
  const Eigen::Vector2d p = vec(r.p), dp = vec(r.dp), ddp = vec(r.ddp), d3p = vec(r.d3p);
  s.p = p + d * dp + d * d / 2 * ddp + d * d * d / 6 * d3p;
  s.dp = dp + d * ddp + d * d / 2 * d3p;
  s.ddp = ddp + d * d3p;
  s.d3p = d3p;
  return control::leader_from_reference(s);
}

control::LeaderInfo from_leader(const protocol::LeaderState& l, double t) {
  // v(τ) = v + v̇ τ, ω(τ) = ω + ω̇ τ; position by Simpson's rule on 4 panels.
  const double d = t - l.t;
  const int n = 4;
  const double h = d / n;
  auto heading = [&](double tau) { return l.theta + l.omega * tau + 0.5 * l.omega_dot * tau * tau; };
  auto speed = [&](double tau) { return l.v + l.v_dot * tau; };
  double x = l.x, y = l.y;
  if (d != 0.0) {
    double sx = 0, sy = 0;
    for (int i = 0; i <= 2 * n; ++i) {
      const double tau = i * h / 2;
      const double w = (i == 0 || i == 2 * n) ? 1 : (i % 2 ? 4 : 2);
      sx += w * speed(tau) * std::cos(heading(tau));
      sy += w * speed(tau) * std::sin(heading(tau));
    }
    x += sx * (h / 2) / 3;
    y += sy * (h / 2) / 3;
  }
  return control::leader_from_motion(x, y, heading(d), speed(d), l.omega + l.omega_dot * d,
                                     l.v_dot, l.omega_dot);
}

}  // namespace

control::LeaderInfo extrapolate(const InputSample& in, double t) {
  if (in.kind == InputKind::kLeader) return from_leader(in.leader, t);
  return from_reference(in.reference, t);
}

}  // namespace testbed::robot
