#include "robot_client/sim_drive.h"

namespace testbed::robot {

SimDrive::SimDrive(const SimSetup& setup) { reset(setup); }

void SimDrive::reset(const SimSetup& setup) {
  robot_ = std::make_unique<sim::SimulatedRobot>(setup.params, setup.start, setup.odometry);
  u_ = {};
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
  return r;
}

DriveReading SimDrive::coast(double dt) {
  u_ = {};
  return read(dt);
}

}  // namespace testbed::robot
