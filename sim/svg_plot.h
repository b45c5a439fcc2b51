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

}  // namespace testbed::sim
