// What a simulated plant offers beyond the Drive interface: it is placed where an
// experiment starts, with the experiment's robot, and it knows its true pose. A real robot
// has neither: RobotAgent then gets no Simulation, refuses the ASSIGN's plant block and
// time scales other than 1, and reports no true pose.
#pragma once

#include <optional>

#include "control/odometry.h"
#include "control/robot_params.h"
#include "scenario/scenario.h"

namespace testbed::robot {

// Everything a simulated plant needs to start an experiment.
struct SimSetup {
  control::RobotParams params;
  control::Pose2 start;
  std::optional<scenario::OdometrySpec> odometry;
};

class Simulation {
 public:
  virtual ~Simulation() = default;
  virtual void reset(const SimSetup& setup) = 0;  // a new plant at rest at setup.start
  virtual control::Pose2 true_pose() const = 0;   // the plant's pose, not the estimate's
};

}  // namespace testbed::robot
