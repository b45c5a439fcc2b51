#include "control/motion_limits.h"

#include <algorithm>

namespace testbed::control {
namespace {

// The acceleration nearest to a within [−a_max, a_max] that keeps x + a dt in
// [−x_max, x_max]; past x_max, the largest deceleration allowed.
double limit_rate(double x, double a, double x_max, double a_max, double dt) {
  const double hi = std::min(a_max, (x_max - x) / dt);
  const double lo = std::max(-a_max, (-x_max - x) / dt);
  if (lo > hi) return x > 0 ? -a_max : a_max;  // |x| above its limit by more than a_max dt
  return std::clamp(a, lo, hi);
}

}  // namespace

LimitedInputs limit_motion(const RobotParams& p, double v, double omega, const BodyInputs& u,
                           double dt) {
  const double a = linear_acceleration(p, v, u.u1);
  const double alpha = angular_acceleration(p, omega, u.u2);
  const double a_ok = limit_rate(v, a, p.max_speed, p.max_accel, dt);
  const double alpha_ok = limit_rate(omega, alpha, p.max_omega, p.max_alpha, dt);
  LimitedInputs out{u, false};
  if (a_ok != a) out.u.u1 = p.m * a_ok + p.eta * v, out.limited = true;
  if (alpha_ok != alpha) out.u.u2 = p.J * alpha_ok + p.gamma * omega, out.limited = true;
  return out;
}

}  // namespace testbed::control
