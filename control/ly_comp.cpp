#include "control/ly_comp.h"

#include <cmath>

namespace testbed::control {

bool parse_ly_comp_mode(std::string_view s, LyCompMode& out) {
  if (s == "none")
    out = LyCompMode::kNone;
  else if (s == "exact")
    out = LyCompMode::kExact;
  else if (s == "smooth")
    out = LyCompMode::kSmooth;
  else
    return false;
  return true;
}

const char* to_string(LyCompMode m) {
  switch (m) {
    case LyCompMode::kNone:
      return "none";
    case LyCompMode::kExact:
      return "exact";
    case LyCompMode::kSmooth:
      return "smooth";
  }
  return "none";
}

bool smooth_lambda_valid(double lambda) {
  return lambda > kSmoothLambdaMin && lambda < kSmoothLambdaMax;
}

LyCompValue ly_comp_exact(double rc, bool rc_infinite, double lambda) {
  if (rc_infinite) return {};
  const double a = std::abs(rc);
  if (a >= lambda) {
    const double q = std::sqrt(rc * rc - lambda * lambda);
    const double sgn = rc > 0 ? 1.0 : (rc < 0 ? -1.0 : 0.0);
    if (q == 0.0) return {sgn * a, 0.0, 0.0};  // |Rc| = λ: the branch's derivative is unbounded
    return {sgn * (a - q), 1.0 - a / q, sgn * lambda * lambda / (q * q * q)};
  }
  return {rc, 1.0, 0.0};
}

namespace {
double poly4(double x, double c4, double c3, double c2, double c1, double c0) {
  return (((c4 * x + c3) * x + c2) * x + c1) * x + c0;
}
}  // namespace

LyCompValue ly_comp_smooth(double rc, bool rc_infinite, double lambda) {
  if (rc_infinite) return {};
  const double G = poly4(lambda, -4.050, 9.8511, -6.286, 1.6154, -0.0772);
  const double eps = poly4(lambda, 6.963, -14.778, 8.7458, -0.0207, 0.1361);
  const double del = poly4(lambda, -8.3333, 15.37, -7.888, 1.7657, -0.0311);
  const double d2 = del * del;
  const double a0 = rc, ap = rc + eps, am = rc - eps;
  LyCompValue out;
  out.value = 2 * G * (2 * std::atan(a0 / del) - std::atan(ap / del) - std::atan(am / del));
  // d/dR atan(u/δ) = δ / (δ² + u²);  d²/dR² = −2 δ u / (δ² + u²)².
  const double q0 = d2 + a0 * a0, qp = d2 + ap * ap, qm = d2 + am * am;
  out.d1 = 2 * G * (2 * del / q0 - del / qp - del / qm);
  out.d2 =
      2 * G * (-4 * del * a0 / (q0 * q0) + 2 * del * ap / (qp * qp) + 2 * del * am / (qm * qm));
  return out;
}

}  // namespace testbed::control
