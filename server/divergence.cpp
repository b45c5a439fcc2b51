#include "server/divergence.h"

#include <cmath>
#include <limits>

namespace testbed::server {

std::optional<Divergence> DivergenceMonitor::note(const std::string& agent, double t, double ex,
                                                  double ey) {
  if (tripped_) return std::nullopt;
  const double e = std::isfinite(ex) && std::isfinite(ey)
                       ? std::hypot(ex, ey)
                       : std::numeric_limits<double>::infinity();
  if (!(e > bound_)) return std::nullopt;
  tripped_ = true;
  return Divergence{agent, e, t};
}

}  // namespace testbed::server
