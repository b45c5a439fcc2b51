// The robot daemon's one interface to its robot (cf. ros2_control's hardware_interface):
// the control loop applies wheel torques and reads the wheel encoders through it, the
// same way for the built-in simulator (SimDrive) and for real hardware.
#pragma once

#include <optional>
#include <string>

#include "control/odometry.h"
#include "control/plant.h"
#include "scenario/scenario.h"

namespace testbed::robot {

struct DriveReading {
  control::WheelDisplacements wheels;  // measured wheel displacements since the last read [m]
  double v = 0;                        // measured linear speed [m/s]
  double omega = 0;                    // measured angular speed [rad/s]
  std::optional<control::Pose2> fix;   // an absolute pose fix (tracker), when one came
  std::optional<control::Pose2> true_pose;  // simulated plants only
  bool fault = false;                  // the drive cannot be trusted: the loop applies zero torque
  std::string fault_reason;
};

// Everything a simulated plant needs to start an experiment.
struct SimSetup {
  control::RobotParams params;
  control::Pose2 start;
  std::optional<scenario::OdometrySpec> odometry;
};

class Drive {
 public:
  virtual ~Drive() = default;
  // Command the wheel torques to hold until the next call [N m].
  virtual void apply(const control::WheelTorques& tau) = 0;
  // Read the sensors once per control period; dt is the period in plant time [s].
  virtual DriveReading read(double dt) = 0;
  // Simulated plants take the experiment's robot and start pose; hardware returns false.
  virtual bool configure_simulation(const SimSetup& setup) = 0;
  virtual bool simulated() const = 0;
};

}  // namespace testbed::robot
