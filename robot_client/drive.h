// The robot daemon's one interface to its robot (cf. ros2_control's hardware_interface):
// the control loop applies wheel torques and reads the wheel encoders through it, the
// same way for the built-in simulator (SimDrive) and for real hardware. What only a
// simulated plant can do (be placed at an experiment's start, tell its true pose) is
// robot_client/simulation.h, not here.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "control/odometry.h"
#include "control/plant.h"

namespace testbed::robot {

// Whether the drive can be trusted this period, and if not, why. Anything but kOk: the
// loop applies zero torque.
enum class DriveStatus : std::uint8_t {
  kOk,
  kPortClosed,      // the serial port is closed (or not there yet)
  kBoardRefused,    // the board's INFO does not match the robot file
  kBadFrameBurst,   // a burst of bad frames (CRC errors)
  kSilent,          // no encoder frame for longer than the silence timeout
  kNoEncoderFrame,  // waiting for the board's first encoder frame
  kNoInfo,          // waiting for the board's INFO frame
  kBoardFault,      // the board reports a fault
  kCommandsLost,    // commands do not reach the board (no COMMAND echo)
};

struct DriveReading {
  control::WheelDisplacements wheels;  // measured wheel displacements since the last read [m]
  double v = 0;                        // measured linear speed [m/s]
  double omega = 0;                    // measured angular speed [rad/s]
  std::optional<control::Pose2> fix;   // an absolute pose fix (tracker), when one came
  DriveStatus status = DriveStatus::kOk;

  bool fault() const { return status != DriveStatus::kOk; }
};

class Drive {
 public:
  virtual ~Drive() = default;
  // Command the wheel torques to hold until the next call [N m].
  virtual void apply(const control::WheelTorques& tau) = 0;
  // Read the sensors once per control period; dt is the period in plant time [s].
  virtual DriveReading read(double dt) = 0;
  // One control period the loop missed (a stall it resynchronised over): a plant that
  // runs in the loop's time steps through it under zero torque and reports what its
  // sensors saw; a real robot moved on by itself, and its drive does nothing.
  virtual DriveReading coast(double dt) = 0;
  // The words for a status this drive reported ("" for kOk): built when asked, on a
  // change, not every faulted period.
  virtual std::string describe(DriveStatus status) const = 0;
};

}  // namespace testbed::robot
