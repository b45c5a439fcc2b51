// A scenario: the formation experiment a file describes, used unchanged offline
// (testbed-sim) and live (testbed-server). The file is JSON with angles in degrees;
// everything in a parsed Scenario is SI with angles in radians.
#pragma once

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "control/controller.h"
#include "control/odometry.h"
#include "control/robot_params.h"
#include "control/trajectory.h"

namespace testbed::scenario {

// Bounds of the fields a scenario sets (docs/scenarios.md, "Bounds"), beyond those below.
// The wire carries rates in 16 bits and a robot's loop runs at a few kHz at most.
inline constexpr int kMaxControlRate = 10000;   // control_rate, log_rate [Hz]
inline constexpr double kMinTimeout = 0.001;    // hold_timeout, stop_timeout [s]
inline constexpr double kMaxHoldTimeout = 1.0;  // [s] of experiment time
inline constexpr double kMaxStopTimeout = 2.0;  // [s] of experiment time
inline constexpr double kMaxPosition = 1e4;     // |x|, |y| of every position in a file [m]
inline constexpr double kMaxOffset = 100;       // |Lxoff|, |Lyoff| [m]
inline constexpr double kMaxSpeed = 20;         // the reference's speed, at its peak [m/s]

// hold_timeout and stop_timeout [s] within their bounds, hold <= stop: what a scenario
// may set, and what a daemon takes in an ASSIGN.
inline bool live_timeouts_valid(double hold, double stop) {
  return hold >= kMinTimeout && hold <= kMaxHoldTimeout && stop >= kMinTimeout &&
         stop <= kMaxStopTimeout && hold <= stop;
}

// A bad scenario. what() is one line naming the source and the field:
//   "scenario.json: agents[2].offset: expected [Lxoff, Lyoff]"
class ScenarioError : public std::runtime_error {
 public:
  ScenarioError(const std::string& source, const std::string& path, const std::string& message);
  const std::string& path() const { return path_; }      // "agents[2].offset"
  const std::string& detail() const { return detail_; }  // "expected [Lxoff, Lyoff]"

 private:
  std::string path_, detail_;
};

enum class ReferenceType { kCircle, kLine, kLemniscate, kCorner, kWaypoints };

struct ReferenceSpec {
  ReferenceType type = ReferenceType::kCircle;
  double speed = 0;      // circle, line: Vd [m/s]
  double turn_rate = 0;  // circle: ωd [rad/s]
  control::Pose2 start;  // circle, line: start pose (file: [x, y, heading_deg])
  double a = 0, c = 0;   // lemniscate: size [m], rate [rad/s]
  Eigen::Vector2d corner = Eigen::Vector2d::Zero();  // corner: c0 [m]
  double in_heading = 0, out_heading = 0;            // corner [rad] (file: degrees)
  double t_corner = 0;                               // corner: tc [s]
  double k = 0;                                      // corner: s(t) = k (t − tc)⁴ [m/s⁴]
  std::vector<control::Waypoint> points;             // waypoints: [[t, x, y], ...]
};

std::unique_ptr<control::Trajectory> make_trajectory(const ReferenceSpec& spec);

struct OdometrySpec {
  control::EncoderConfig encoder;  // ticks_per_rev, zeta, noise, seed
  int fix_every = 0;               // absolute position fix every N control periods; 0 = never
};

// What a follower does when its robot leader is lost (live runs; issue 6).
enum class LeaderLossPolicy { kStop, kReference };

struct AgentSpec {
  std::string id;                    // unique; live, the daemon of this name plays it
  std::string robot;                 // name in Scenario::robots or a built-in robot
  control::RobotParams params;       // resolved from `robot`
  std::string leader;                // "reference" or another agent's id
  control::Pose2 start;              // start pose (file: [x, y, heading_deg]); starts at rest
  control::FollowerConfig follower;  // offset, ly_comp, ly_derivatives, gains (merged)
  std::optional<OdometrySpec> odometry;

  bool follows_reference() const { return leader == "reference"; }
};

struct Scenario {
  std::string name;
  double duration = 0;         // simulated time [s], > 0
  int control_rate = 100;      // [Hz]
  int substeps = 1;            // RK4 steps per control period
  int log_rate = 0;            // [Hz]; divides control_rate; 0 in the file means control_rate
  int stream_rate = 50;        // live: REFERENCE stream rate [Hz]
  double hold_timeout = 0.25;  // live: keep extrapolating this long without input [s]
  double stop_timeout = 1.0;   // live: controlled stop after this long without input [s]
  // live: a robot whose reported |e| passes this diverges, and the server ends the experiment
  // with a `diverged` event (server/divergence.h) [m], in (0, 1000]
  double divergence_bound = 5.0;
  LeaderLossPolicy leader_loss = LeaderLossPolicy::kStop;
  control::Gains gains;  // scenario-wide gains; agents may override each
  std::map<std::string, control::RobotParams> robots;  // robots defined in the file
  ReferenceSpec reference;
  std::vector<AgentSpec> agents;  // in file order
  nlohmann::json source_json;     // the file as given

  // Indices into agents, leaders before their followers (stable for ties).
  std::vector<std::size_t> evaluation_order() const;
  // Index of agent `id`, or -1.
  int agent_index(const std::string& id) const;
};

// Parse and validate. `source` names the input in messages (a file name, "request body").
// Throws ScenarioError on the first problem found; never accepts a bad file silently.
Scenario parse_scenario(const nlohmann::json& j, const std::string& source);
// Parse JSON text (syntax errors are ScenarioErrors too, with line and column).
Scenario parse_scenario_text(const std::string& text, const std::string& source);
// Read and parse a file; `source` in messages is the path as given.
Scenario load_scenario_file(const std::string& path);

// Robot parameters, gains, follower and odometry blocks as JSON: scenario/config_json.h.

// Orders agents leaders first; throws ScenarioError (path "agents[i].leader") on an
// unknown leader or a cycle. Exposed for tests.
std::vector<std::size_t> topological_order(const std::vector<AgentSpec>& agents,
                                           const std::string& source);

}  // namespace testbed::scenario
