#include "server/divergence.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace testbed::server {

std::optional<Divergence> DivergenceMonitor::note(const std::string& agent, double t, double ex,
                                                  double ey) {
  if (tripped_) return std::nullopt;
  const double e = std::isfinite(ex) && std::isfinite(ey)
                       ? std::hypot(ex, ey)
                       : std::numeric_limits<double>::infinity();
  if (std::isfinite(e)) {
    if (!(e > bound_)) {
      least_above_.erase(agent);
      return std::nullopt;
    }
    auto [it, first] = least_above_.try_emplace(agent, e);
    if (first || e < kGrowth * it->second) {
      it->second = std::min(it->second, e);
      return std::nullopt;
    }
  }
  tripped_ = true;
  return Divergence{agent, e, t};
}

}  // namespace testbed::server
