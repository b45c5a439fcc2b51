// What testbed-sim writes: samples.csv, summary.json, and the data behind plot.svg.
#pragma once

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/plot_series.h"
#include "sim/simulator.h"
#include "sim/svg_plot.h"

namespace testbed::sim {

// The samples.csv header (also used by `testbed-db export`).
inline constexpr const char* kSamplesCsvHeader =
    "t,agent,x,y,theta,v,omega,ex,ey,u1,u2,tau_r,tau_l";

// Appends one samples.csv row (numbers with 17 significant digits: round-trip exact).
void append_csv_row(std::string& out, const std::string& agent_id, const AgentTick& tick);

// Buffered writer of samples.csv. Throws std::runtime_error if the file cannot be written.
class CsvSampleWriter {
 public:
  CsvSampleWriter(const std::string& path, const scenario::Scenario& scenario);
  ~CsvSampleWriter();
  CsvSampleWriter(const CsvSampleWriter&) = delete;
  CsvSampleWriter& operator=(const CsvSampleWriter&) = delete;
  void write(const AgentTick& tick);
  void close();  // flushes; throws on a write error

 private:
  void flush();
  const scenario::Scenario& sc_;
  std::string path_;
  std::FILE* f_ = nullptr;
  std::string buf_;
};

// summary.json: per agent final |e|, RMS and max |e| over the second half, max |τ|,
// the time |e| last exceeded 0.05 m and, for odometry agents, max |z| over the second
// half beside the Theorem 2 bound (γ′ = 0.5) and the max estimate error.
nlohmann::json make_summary(const scenario::Scenario& scenario,
                            const std::vector<AgentStats>& stats);

inline constexpr double kTheorem2GammaPrime = 0.5;

// Collects the poses behind the SVG figure from the log ticks, each series (the reference
// and every agent) decimated to plot_series_capacity(agents) poses: its memory does not
// grow with the run's duration (issue 12.14).
class PlotCollector {
 public:
  // capacity: poses kept by stride per series; 0 = plot_series_capacity(agents).
  PlotCollector(const scenario::Scenario& scenario, const control::Trajectory& reference,
                std::size_t capacity = 0);
  void add(const AgentTick& tick);
  PlotData data() const;
  // Poses held now, over every series (at most (agents + 1) × (capacity + 11)).
  std::size_t poses_held() const;

 private:
  const control::Trajectory& ref_;
  std::string title_;
  std::vector<std::pair<std::string, std::string>> ids_;  // id, leader
  PlotSeries reference_;
  std::vector<PlotSeries> agents_;
  double last_ref_t_ = -1;
};

}  // namespace testbed::sim
