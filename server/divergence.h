// Detects a diverging robot from its reports (issue 12.4): a robot whose tracking error |e|
// is not finite, or is above the scenario's `divergence_bound` and still growing (10 % above
// the least it has been since it passed the bound), diverges, and the hub then ends
// the experiment (the robots' controlled stop) with a `diverged` event rather than let its
// law command ever larger torques. A pure function of what it is given (no clock, no IO): the
// hub feeds it each robot's newest STATE. A robot above the bound whose |e| falls (one coming
// back from a stop or an outage, whose slot has moved on) is not diverging.
#pragma once

#include <cstddef>
#include <map>
#include <optional>
#include <string>

namespace testbed::server {

// What the monitor found: the first report beyond the bound.
struct Divergence {
  std::string agent;  // the agent id
  double error = 0;   // |e| reported [m] (infinite if a component was not finite)
  double t = 0;       // the report's experiment time [s]
};

class DivergenceMonitor {
 public:
  // bound: |e| above it is divergence [m], > 0 (the scenario's `divergence_bound`, 5 m by
  // default: above every start error and transient of the repository's scenarios, the largest
  // 1.98 m, lemniscate_wedge's a4 at its start; below where a lab's robots would leave the room).
  explicit DivergenceMonitor(double bound) : bound_(bound) {}

  // One report of `agent` at experiment time t with error (ex, ey) in its body frame [m].
  // Returns the divergence the first time one is seen (then nothing: the experiment ends once).
  std::optional<Divergence> note(const std::string& agent, double t, double ex, double ey);

  double bound() const { return bound_; }
  bool tripped() const { return tripped_; }

  // Growth above the bound that is divergence: this factor over the least |e| since it passed.
  static constexpr double kGrowth = 1.1;

 private:
  double bound_;
  bool tripped_ = false;
  std::map<std::string, double> least_above_;  // agents above the bound: their least |e| since [m]
};

}  // namespace testbed::server
