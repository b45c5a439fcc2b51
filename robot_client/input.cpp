#include "robot_client/input.h"

#include <algorithm>
#include <cmath>

namespace testbed::robot {
namespace {

Eigen::Vector2d vec(const std::array<double, 2>& a) { return {a[0], a[1]}; }

// Position by Simpson's rule: ∫₀ᵈ v(τ) (cos θ(τ), sin θ(τ)) dτ, with panels of at most
// 50 ms (a horizon of 0.5 s, a latency of 50 ms at time scale 10, takes 10).
template <class Speed, class Heading>
Eigen::Vector2d travel(double d, Speed speed, Heading heading) {
  const int n = std::clamp(static_cast<int>(std::ceil(std::abs(d) / 0.05)), 4, 64);
  const double h = d / n;
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int i = 0; i <= 2 * n; ++i) {
    const double tau = i * h / 2;
    const double w = (i == 0 || i == 2 * n) ? 1 : (i % 2 ? 4 : 2);
    sum += w * speed(tau) * Eigen::Vector2d(std::cos(heading(tau)), std::sin(heading(tau)));
  }
  return sum * (h / 2) / 3;
}

// Below this speed the reference's heading is not defined well enough to extrapolate along
// it (a corner reference stops there): the Cartesian Taylor expansion instead [m/s].
constexpr double kMinAlongPathSpeed = 1e-3;

control::LeaderInfo from_reference(const protocol::Reference& r, double t) {
  const double d = t - r.t;
  if (d != 0.0 && r.vd >= kMinAlongPathSpeed) {
    // Along the path: Vd and ωd to second order, the heading integrated from them. Exact
    // for circles and lines at any horizon; a Cartesian Taylor expansion of the same order
    // drifts off the circle as d⁴ (about 1e-5 m/s of ṗ at 0.5 s on the paper's circle,
    // which the law turns into |e| of some µm).
    const double th0 = std::atan2(r.dp[1], r.dp[0]);
    auto speed = [&](double s) { return r.vd + r.vd_dot * s + 0.5 * r.vd_ddot * s * s; };
    auto turn = [&](double s) { return r.omegad + r.omegad_dot * s + 0.5 * r.omegad_ddot * s * s; };
    auto heading = [&](double s) {
      return th0 + r.omegad * s + 0.5 * r.omegad_dot * s * s + r.omegad_ddot * s * s * s / 6;
    };
    const Eigen::Vector2d p = vec(r.p) + travel(d, speed, heading);
    control::LeaderInfo li =
        control::leader_from_motion(p.x(), p.y(), heading(d), speed(d), turn(d),
                                    r.vd_dot + r.vd_ddot * d, r.omegad_dot + r.omegad_ddot * d);
    li.vd_ddot = r.vd_ddot, li.omegad_ddot = r.omegad_ddot;
    return li;
  }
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

control::LeaderInfo from_leader(const protocol::LeaderState& l, double t, double rate_horizon) {
  // v(τ) = v + v̇ c(τ), ω(τ) = ω + ω̇ c(τ) with c(τ) = τ clamped to ±rate_horizon: the
  // reported accelerations are those of this instant, and a robot's controller changes
  // them within a fraction of a second; held for longer they turn a braking leader round
  // in the prediction. Position by Simpson's rule.
  const double d = t - l.t;
  const double a = rate_horizon;
  auto clip = [&](double tau) { return std::clamp(tau, -a, a); };
  auto rate_integral = [&](double tau) {  // ∫₀^τ c(s) ds
    return std::abs(tau) <= a ? 0.5 * tau * tau : a * std::abs(tau) - 0.5 * a * a;
  };
  auto heading = [&](double tau) {
    return l.theta + l.omega * tau + l.omega_dot * rate_integral(tau);
  };
  auto speed = [&](double tau) { return l.v + l.v_dot * clip(tau); };
  double x = l.x, y = l.y;
  if (d != 0.0) {
    const Eigen::Vector2d s = travel(d, speed, heading);
    x += s.x();
    y += s.y();
  }
  const bool accelerating = std::abs(d) < a;
  return control::leader_from_motion(x, y, heading(d), speed(d), l.omega + l.omega_dot * clip(d),
                                     accelerating ? l.v_dot : 0.0,
                                     accelerating ? l.omega_dot : 0.0);
}

}  // namespace

control::LeaderInfo extrapolate(const InputSample& in, double t, double rate_horizon) {
  if (in.kind == InputKind::kLeader) return from_leader(in.leader, t, rate_horizon);
  return from_reference(in.reference, t);
}

bool awaits_leader_tick(const InputSample& newest, std::uint32_t experiment, double t,
                        int control_rate) {
  if (newest.kind != InputKind::kLeader || experiment == 0 || newest.experiment != experiment)
    return false;
  const double period = 1.0 / std::max(1, control_rate);
  return newest.leader.t < t - 0.5 * period && newest.leader.t >= t - (kLeaderWait + 0.5) * period;
}

}  // namespace testbed::robot
