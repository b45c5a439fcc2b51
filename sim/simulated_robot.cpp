#include "sim/simulated_robot.h"

namespace testbed::sim {

SimulatedRobot::SimulatedRobot(const control::RobotParams& params, const control::Pose2& start,
                               const std::optional<scenario::OdometrySpec>& odometry, int substeps)
    : params_(params), state_{start.x, start.y, start.theta, 0.0, 0.0}, substeps_(substeps) {
  if (odometry) {
    encoder_.emplace(odometry->encoder, params.r);
    fix_every_ = odometry->fix_every;
  }
}

SensedPeriod SimulatedRobot::advance(const control::BodyInputs& u, double dt) {
  const double theta0 = state_.theta;
  const double h = dt / substeps_;
  double distance = 0;
  for (int j = 0; j < substeps_; ++j) {
    double ds = 0;
    state_ = control::rk4_step(params_, state_, u, h, &ds);
    distance += ds;
  }
  SensedPeriod out;
  out.wheels = control::wheel_displacements(distance, state_.theta - theta0, params_.l);
  if (encoder_) out.wheels = encoder_->read(out.wheels.right, out.wheels.left);
  ++periods_;
  if (fix_every_ > 0 && periods_ % fix_every_ == 0) out.fix = pose();
  return out;
}

}  // namespace testbed::sim
