#include "control/controller.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace testbed::control {
namespace {

using Eigen::Matrix2d;
using Eigen::Vector2d;

[[noreturn]] void bad(const char* field, const std::string& rule, double got) {
  char buf[32];  // the shortest text that reads back as `got`
  const std::string g(buf, std::to_chars(buf, buf + sizeof buf, got).ptr);
  throw std::invalid_argument(std::string(field) + ": " + rule + " (got " + g + ")");
}

constexpr double kTiny = 1e-12;

}  // namespace

void Gains::validate() const {
  // Gains beyond 1000 1/s are faster than any robot's loop; L keeps LX >= 1 mm, so that
  // J / LX and LY / LX stay finite (docs/scenarios.md, "Bounds").
  if (!(Ke >= 0.001 && Ke <= 1000)) bad("Ke", "must be in 0.001..1000 1/s", Ke);
  if (!(Kz >= 0.001 && Kz <= 1000)) bad("Kz", "must be in 0.001..1000 1/s", Kz);
  if (!(L >= 0.001 && L <= 10)) bad("L", "must be in 0.001..10 m", L);
}

void FollowerConfig::validate() const {
  gains.validate();
  if (!(std::isfinite(lx_off) && lx_off >= 0)) bad("offset", "Lxoff must be >= 0", lx_off);
  if (!std::isfinite(ly_off)) bad("offset", "Lyoff must be finite", ly_off);
  if (ly_comp == LyCompMode::kSmooth && !smooth_lambda_valid(lx_off))
    bad("ly_comp", "smooth needs 0 < Lxoff < 0.9 m, the range its fit is valid for; use exact",
        lx_off);
  if (ly_derivatives && ly_comp == LyCompMode::kExact)
    throw std::invalid_argument(
        "ly_derivatives: needs ly_comp smooth or none (exact is not differentiable at |Rc| = "
        "Lxoff)");
}

FollowerConfig pure_tracking(const Gains& gains) {
  FollowerConfig c;
  c.gains = gains;
  return c;
}

LeaderInfo leader_from_reference(const ReferenceSample& r) {
  LeaderInfo li;
  li.p = r.p;
  li.dp = r.dp;
  li.ddp = r.ddp;
  const double v2 = r.dp.squaredNorm();
  if (v2 <= kTiny * kTiny) return li;  // at rest: Vd = ωd = 0
  const double vd = std::sqrt(v2);
  // Vd = |ṗ|, N = ẋÿ − ẏẍ, ωd = N / Vd².
  const double pd_dd = r.dp.dot(r.ddp);  // ½ d(V²)/dt
  const double n = r.dp.x() * r.ddp.y() - r.dp.y() * r.ddp.x();
  const double n_dot = r.dp.x() * r.d3p.y() - r.dp.y() * r.d3p.x();
  const double n_ddot =
      r.ddp.x() * r.d3p.y() - r.ddp.y() * r.d3p.x() + r.dp.x() * r.d4p.y() - r.dp.y() * r.d4p.x();
  const double w2_dot = 2 * pd_dd;                                     // d(V²)/dt
  const double w2_ddot = 2 * (r.ddp.squaredNorm() + r.dp.dot(r.d3p));  // d²(V²)/dt²
  li.vd = vd;
  li.vd_dot = pd_dd / vd;
  li.vd_ddot = (w2_ddot / 2 - li.vd_dot * li.vd_dot) / vd;  // from V² = w2: V V̈ + V̇² = ẅ2/2
  li.omegad = n / v2;
  li.omegad_dot = (n_dot - li.omegad * w2_dot) / v2;
  li.omegad_ddot = (n_ddot - 2 * li.omegad_dot * w2_dot - li.omegad * w2_ddot) / v2;
  return li;
}

LeaderInfo leader_from_motion(double x, double y, double theta, double v, double omega,
                              double v_dot, double omega_dot) {
  LeaderInfo li;
  const Vector2d t(std::cos(theta), std::sin(theta));
  const Vector2d n(-t.y(), t.x());
  li.p = {x, y};
  li.dp = v * t;
  li.ddp = v_dot * t + v * omega * n;
  li.vd = v;
  li.omegad = omega;
  li.vd_dot = v_dot;
  li.omegad_dot = omega_dot;
  return li;
}

LeaderInfo leader_from_robot(const RobotParams& params, const RobotState& s, const BodyInputs& u) {
  return leader_from_motion(s.x, s.y, s.theta, s.v, s.omega, linear_acceleration(params, s.v, u.u1),
                            angular_acceleration(params, s.omega, u.u2));
}

namespace {

// LY and, if asked, its rates from the leader's curvature.
void lateral_offset(const FollowerConfig& c, const LeaderInfo& li, ControlOutput& out) {
  out.ly = c.ly_off;
  if (c.ly_comp == LyCompMode::kNone) return;
  const bool straight = std::abs(li.omegad) <= kTiny;
  const double rc = straight ? 0.0 : li.vd / li.omegad;
  const LyCompValue f = c.ly_comp == LyCompMode::kExact ? ly_comp_exact(rc, straight, c.lx_off)
                                                        : ly_comp_smooth(rc, straight, c.lx_off);
  out.ly += f.value;
  if (!c.ly_derivatives || straight) return;
  // Rc = V/ω:  Ṙ = (V̇ω − Vω̇)/ω²,  R̈ = (V̈ − 2Ṙω̇ − Rω̈)/ω.
  const double w = li.omegad;
  const double rc_dot = (li.vd_dot * w - li.vd * li.omegad_dot) / (w * w);
  const double rc_ddot = (li.vd_ddot - 2 * rc_dot * li.omegad_dot - rc * li.omegad_ddot) / w;
  out.ly_dot = f.d1 * rc_dot;
  out.ly_ddot = f.d2 * rc_dot * rc_dot + f.d1 * rc_ddot;
}

}  // namespace

ControlOutput compute_control(const RobotParams& params, const FollowerConfig& config,
                              const RobotState& s, const LeaderInfo& li) noexcept {
  ControlOutput out;
  const Gains& g = config.gains;
  lateral_offset(config, li, out);
  out.lx = g.L + config.lx_off;
  const double lx = out.lx, ly = out.ly;

  const double c = std::cos(s.theta), sn = std::sin(s.theta);
  Matrix2d R;
  R << c, sn, -sn, c;
  Matrix2d S;
  S << 0, -s.omega, s.omega, 0;
  Matrix2d A;
  A << 1, -ly, 0, lx;
  const Vector2d vel(s.v, s.omega);
  const Vector2d ly_dot_vec(0, out.ly_dot);

  const Vector2d R_dp = R * li.dp;
  out.e = R * (s.position() - li.p) + Vector2d(lx, ly);
  const Vector2d A_vel = A * vel;
  out.e_dot = -S * out.e + A_vel - R_dp + ly_dot_vec;
  out.z = A_vel - (R_dp - ly_dot_vec - g.Ke * out.e);

  Vector2d h(
      params.gamma * ly / params.J * s.omega - params.eta / params.m * s.v - out.ly_dot * s.omega,
      -params.gamma * lx / params.J * s.omega);
  h += S * R_dp - R * li.ddp + Vector2d(0, out.ly_ddot) + g.Ke * out.e_dot + out.e;
  const Vector2d w = -h - g.Kz * out.z;

  out.u_cmd = {params.m * (w.x() + ly / lx * w.y()), params.J / lx * w.y()};
  out.u = out.u_cmd;
  out.tau = to_torques(params, out.u_cmd);
  if (params.max_torque) {
    const double lim = *params.max_torque;
    const WheelTorques cl{std::clamp(out.tau.right, -lim, lim),
                          std::clamp(out.tau.left, -lim, lim)};
    out.saturated = cl.right != out.tau.right || cl.left != out.tau.left;
    if (out.saturated) {
      out.tau = cl;
      out.u = to_inputs(params, cl);
    }
  }
  return out;
}

}  // namespace testbed::control
