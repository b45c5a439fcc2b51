// Physical parameters of one differential-drive robot (spec section 1, paper Table I).
// Immutable once validated; passed by const reference to every model function.
#pragma once

#include <optional>
#include <string_view>

namespace testbed::control {

// Default motion limits of a robot (RobotParams below), for a robot whose file or scenario
// gives none: about twice the paper's cruise speed (0.42 to 0.58 m/s), half a g/20 of
// acceleration, and turn rates well above the paper's (0.1 to 0.5 rad/s).
inline constexpr double kDefaultMaxSpeed = 1.0;   // [m/s]
inline constexpr double kDefaultMaxAccel = 0.5;   // [m/s²]
inline constexpr double kDefaultMaxOmega = 2.0;   // [rad/s]
inline constexpr double kDefaultMaxAlpha = 3.0;   // [rad/s²]

struct RobotParams {
  double m = 0;                      // mass [kg], > 0
  double J = 0;                      // moment of inertia about the vertical axis [kg m²], > 0
  double eta = 0;                    // viscous friction on v [kg/s], >= 0
  double gamma = 0;                  // rotational friction on ω [kg m²/s], >= 0
  double l = 0;                      // half the distance between the wheels [m], > 0
  double r = 0;                      // wheel radius [m], > 0
  std::optional<double> max_torque;  // per-wheel torque limit [N m], > 0 if set
  // Motion limits, all > 0. The law itself is not limited (the paper's runs are exact);
  // a robot coming back to its slot after a hold, a stop or a stall of its process (mode
  // `rejoining`, robot_client/robot_agent.h) is: |v| <= max_speed, |v̇| <= max_accel,
  // |ω| <= max_omega, |ω̇| <= max_alpha (control/motion_limits.h).
  double max_speed = kDefaultMaxSpeed;  // [m/s]
  double max_accel = kDefaultMaxAccel;  // [m/s²]
  double max_omega = kDefaultMaxOmega;  // [rad/s]
  double max_alpha = kDefaultMaxAlpha;  // [rad/s²]

  // Throws std::invalid_argument naming the field, e.g. "m: must be > 0 (got -1)".
  void validate() const;
};

// Agent 1 and agent 2 of the paper's Table I.
RobotParams agent1_params();
RobotParams agent2_params();
// "agent1" / "agent2"; std::nullopt for any other name.
std::optional<RobotParams> builtin_robot(std::string_view name);

}  // namespace testbed::control
