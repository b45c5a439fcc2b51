#include "control/diagnostics.h"

namespace testbed::control {

Lyapunov lyapunov(const Gains& g, const ControlOutput& o) {
  Lyapunov l;
  const double e2 = o.e.squaredNorm(), z2 = o.z.squaredNorm();
  l.V1 = 0.5 * e2;
  l.V2 = 0.5 * (e2 + z2);
  l.V1_dot = -g.Ke * e2 + o.e.dot(o.z);
  l.V2_dot = -g.Ke * e2 - g.Kz * z2;
  return l;
}

}  // namespace testbed::control
