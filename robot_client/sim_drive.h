// The built-in simulated plant behind the Drive interface: sim::SimulatedRobot integrated
// in experiment time, with its encoder model and absolute-fix schedule.
#pragma once

#include <memory>

#include "robot_client/drive.h"
#include "robot_client/simulation.h"
#include "sim/simulated_robot.h"

namespace testbed::robot {

class SimDrive final : public Drive, public Simulation {
 public:
  explicit SimDrive(const SimSetup& setup);
  void apply(const control::WheelTorques& tau) override;
  DriveReading read(double dt) override;
  DriveReading coast(double dt) override;                          // apply({}), then read(dt)
  std::string describe(DriveStatus) const override { return {}; }  // always kOk
  void reset(const SimSetup& setup) override;
  control::Pose2 true_pose() const override { return robot_->pose(); }

  const control::RobotState& true_state() const { return robot_->state(); }

 private:
  std::unique_ptr<sim::SimulatedRobot> robot_;
  control::BodyInputs u_;
};

}  // namespace testbed::robot
