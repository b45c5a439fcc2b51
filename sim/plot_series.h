// A plot's time series kept to a bounded size, whatever the run's duration (issue 12.14):
// `testbed-sim --plot` holds what plot.svg draws in memory, so a long run must not grow it.
//
// Decimation by stride: every pose is kept while they fit in `capacity`; when one more
// would overflow it, every second kept pose is dropped and the stride doubles (1, 2, 4, …),
// so the kept poses are those of index 0, s, 2s, … of the series (s the stride). Besides
// them, whatever the stride, a series keeps the poses that fix the figure's frame:
//   - the newest pose (the end of the lines and of the time axis),
//   - the extremes write_svg_plot sizes its panels from: least and greatest x and y (of
//     poses with finite x and y), least positive and greatest finite |e|,
//   - the first pose at or after each of the `pins` times (the snapshot instants at
//     which write_svg_plot draws the robots; see snapshot_times()).
// So a series of n ≤ capacity poses is kept whole (its figure is the one drawn from every
// pose), and a longer one draws the same axes, ticks, decades and robots, with lines
// through between capacity / 2 and capacity + 12 of its true poses (write_svg_plot draws
// at most 2 001 points a line anyway). Memory: O(capacity), not O(duration).
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <vector>

#include "sim/svg_plot.h"

namespace testbed::sim {

class PlotSeries {
 public:
  // capacity ≥ 2; pins in ascending order [s].
  explicit PlotSeries(std::size_t capacity, std::vector<double> pins = {});

  void add(const PlotPose& pose);  // poses in time order
  // The poses kept, in time order (each once).
  std::vector<PlotPose> poses() const;

  std::size_t seen() const { return seen_; }      // poses added
  std::size_t stride() const { return stride_; }  // 1, 2, 4, …
  std::size_t capacity() const { return capacity_; }
  std::size_t held() const;  // poses held now: ≤ capacity + 7 + pins

 private:
  struct Indexed {
    std::size_t i = 0;  // index in the series
    PlotPose pose;
  };
  void track_extremes(const Indexed& p);

  std::size_t capacity_;
  std::vector<double> pins_;
  std::size_t stride_ = 1;
  std::size_t seen_ = 0;
  std::vector<PlotPose> kept_;   // index 0, s, 2s, … of the series
  std::vector<Indexed> pinned_;  // first pose at or after pins_[0], pins_[1], …
  std::array<std::optional<Indexed>, 6>
      extremes_;                 // min x, max x, min y, max y, min |e| > 0, max |e|
  std::optional<Indexed> last_;  // the newest pose
};

// Poses kept by stride per series (the reference and each agent) for a run of `agents`
// agents: 2^20 poses (≈ 40 MB) in all, at least 4 096 a series. The paper's scenarios
// (at most 30 001 log ticks, 4 agents: capacity 209 715) are kept whole.
std::size_t plot_series_capacity(std::size_t agents);

}  // namespace testbed::sim
