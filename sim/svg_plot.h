// A self-contained SVG figure of a run, in the style of the paper's figures:
// left, the paths in the plane with the reference and, at a few instants, every
// robot drawn as an oriented triangle and the leader–follower links dotted;
// right, |e| of every agent over time on a log axis.
#pragma once

#include <ostream>
#include <string>
#include <vector>

namespace testbed::sim {

struct PlotPose {
  double t = 0;      // [s]
  double x = 0;      // [m]
  double y = 0;      // [m]
  double theta = 0;  // [rad]
  double error = 0;  // |e| [m]
};

struct PlotAgent {
  std::string id;
  std::string leader;          // "reference" or another agent's id
  std::vector<PlotPose> path;  // in time order, same times for every agent
};

struct PlotData {
  std::string title;
  std::vector<PlotPose> reference;  // reference path (error unused), same times
  std::vector<PlotAgent> agents;
  int snapshots = 4;  // instants at which robots and links are drawn
};

// Writes a complete SVG document (no external resources). Empty series are allowed.
void write_svg_plot(std::ostream& os, const PlotData& data);

// The instants [s] at which write_svg_plot draws the robots, for series spanning [t0, t1]
// and `snapshots` instants: evenly spread from t0 to t1 (t1 alone when t1 ≤ t0). At each,
// a series is drawn at its first pose at or after the instant (less 1e-9 s), or its last.
std::vector<double> snapshot_times(double t0, double t1, int snapshots);

}  // namespace testbed::sim
