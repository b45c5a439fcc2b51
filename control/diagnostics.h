// Lyapunov diagnostics of the law (spec section 2, Theorem 1).
#pragma once

#include "control/controller.h"

namespace testbed::control {

struct Lyapunov {
  double V1 = 0;      // ½ eᵀe [m²]
  double V2 = 0;      // ½ eᵀe + ½ zᵀz
  double V1_dot = 0;  // predicted −Ke|e|² + eᵀz
  double V2_dot = 0;  // predicted −Ke|e|² − Kz|z|² (exact while unsaturated)
};

Lyapunov lyapunov(const Gains& gains, const ControlOutput& out);

}  // namespace testbed::control
