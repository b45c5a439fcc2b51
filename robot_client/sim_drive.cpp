#include "robot_client/sim_drive.h"

namespace testbed::robot {

SimDrive::SimDrive(const SimSetup& setup) { configure_simulation(setup); }

bool SimDrive::configure_simulation(const SimSetup& setup) {
  robot_ = std::make_unique<sim::SimulatedRobot>(setup.params, setup.start, setup.odometry);
  u_ = {};
  return true;
}

void SimDrive::apply(const control::WheelTorques& tau) {
  u_ = control::to_inputs(robot_->params(), tau);
}

DriveReading SimDrive::read(double dt) {
  DriveReading r;
  if (dt > 0) {
    const sim::SensedPeriod p = robot_->advance(u_, dt);
    r.wheels = p.wheels;
    r.fix = p.fix;
  }
  r.v = robot_->state().v;
  r.omega = robot_->state().omega;
  r.true_pose = robot_->pose();
  return r;
}

}  // namespace testbed::robot
