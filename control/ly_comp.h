// Curvature compensation LYcomp(Rc) of the lateral offset (spec section 2, eq. 5–6).
// λ = Lxoff [m], Rc = Vd / ωd the leader's signed radius of curvature [m].
#pragma once

#include <string_view>

namespace testbed::control {

enum class LyCompMode { kNone, kExact, kSmooth };

// "none" | "exact" | "smooth"; false on anything else.
bool parse_ly_comp_mode(std::string_view s, LyCompMode& out);
const char* to_string(LyCompMode m);

// The smooth approximation's fit is valid for 0 < λ < 0.9 only.
inline constexpr double kSmoothLambdaMin = 0.0;
inline constexpr double kSmoothLambdaMax = 0.9;
bool smooth_lambda_valid(double lambda);

// LYcomp and its first two derivatives with respect to Rc.
struct LyCompValue {
  double value = 0;  // LYcomp [m]
  double d1 = 0;     // dLYcomp/dRc [-]
  double d2 = 0;     // d²LYcomp/dRc² [1/m]
};

// Exact law (eq. 5). rc_infinite means ωd = 0 (straight leader): LYcomp = 0.
// The derivatives are those of the branch Rc is on (unbounded at |Rc| = λ).
LyCompValue ly_comp_exact(double rc, bool rc_infinite, double lambda);

// Smooth approximation (eq. 6) with the authors' fitted G, ε, δ.
// Precondition: smooth_lambda_valid(lambda) (checked by FollowerConfig::validate).
LyCompValue ly_comp_smooth(double rc, bool rc_infinite, double lambda);

}  // namespace testbed::control
