// One simulated robot: the plant of spec section 1 integrated under held inputs, with
// the encoder model and the absolute-fix schedule of spec section 6. Used by the
// offline Simulator and by the robot daemon's SimDrive, so both run the same plant.
#pragma once

#include <optional>

#include "control/odometry.h"
#include "control/plant.h"
#include "scenario/scenario.h"

namespace testbed::sim {

// What the robot's sensors give after one period.
struct SensedPeriod {
  control::WheelDisplacements wheels;   // measured wheel displacements of the period [m]
  std::optional<control::Pose2> fix;    // an absolute pose fix, when one is due
};

class SimulatedRobot {
 public:
  // Without `odometry`, the encoders are ideal and an absolute fix comes every period
  // (a perfect overhead tracker), so the controller sees the true pose.
  SimulatedRobot(const control::RobotParams& params, const control::Pose2& start,
                 const std::optional<scenario::OdometrySpec>& odometry, int substeps = 1);

  // Integrates the plant over dt [s] under the held input u (substeps RK4 steps).
  SensedPeriod advance(const control::BodyInputs& u, double dt);

  const control::RobotState& state() const { return state_; }  // the true state
  const control::RobotParams& params() const { return params_; }
  control::Pose2 pose() const { return {state_.x, state_.y, state_.theta}; }

 private:
  control::RobotParams params_;
  control::RobotState state_;
  std::optional<control::EncoderModel> encoder_;
  int fix_every_ = 1;
  int substeps_ = 1;
  long periods_ = 0;
};

}  // namespace testbed::sim
