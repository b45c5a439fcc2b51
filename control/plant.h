// The dynamic unicycle (spec section 1, paper eq. 1–3):
//   ẋ = v cos θ,  ẏ = v sin θ,  θ̇ = ω,  m v̇ = −η v + u1,  J ω̇ = −γ ω + u2,
//   u1 = (τr + τl) / r,  u2 = l (τr − τl) / r.
// Pure functions of (params, state, input); time is never read here.
#pragma once

#include <Eigen/Core>

#include "control/robot_params.h"

namespace testbed::control {

struct RobotState {
  double x = 0;      // position in {U} [m]
  double y = 0;      // position in {U} [m]
  double theta = 0;  // heading, counter-clockwise from x [rad]
  double v = 0;      // linear speed along the body x axis [m/s]
  double omega = 0;  // angular speed [rad/s]

  Eigen::Vector2d position() const { return {x, y}; }
};

struct WheelTorques {
  double right = 0;  // τr [N m]
  double left = 0;   // τl [N m]
};

struct BodyInputs {
  double u1 = 0;  // force along the body x axis [N]
  double u2 = 0;  // torque about the vertical axis [N m]
};

BodyInputs to_inputs(const RobotParams& p, const WheelTorques& tau);
WheelTorques to_torques(const RobotParams& p, const BodyInputs& u);

// v̇ and ω̇ under input u.
double linear_acceleration(const RobotParams& p, double v, double u1);
double angular_acceleration(const RobotParams& p, double omega, double u2);

// ṡ for the state s = (x, y, θ, v, ω), stored in a RobotState.
RobotState derivative(const RobotParams& p, const RobotState& s, const BodyInputs& u);

// One classic RK4 step of length dt [s] with u held. If distance is given, it receives
// ∫ v dt over the step (integrated with the same scheme), for wheel odometry.
RobotState rk4_step(const RobotParams& p, const RobotState& s, const BodyInputs& u, double dt,
                    double* distance = nullptr);

}  // namespace testbed::control
