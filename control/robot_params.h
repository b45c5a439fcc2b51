// Physical parameters of one differential-drive robot (spec section 1, paper Table I).
// Immutable once validated; passed by const reference to every model function.
#pragma once

#include <optional>
#include <string_view>

namespace testbed::control {

struct RobotParams {
  double m = 0;                      // mass [kg], > 0
  double J = 0;                      // moment of inertia about the vertical axis [kg m²], > 0
  double eta = 0;                    // viscous friction on v [kg/s], >= 0
  double gamma = 0;                  // rotational friction on ω [kg m²/s], >= 0
  double l = 0;                      // half the distance between the wheels [m], > 0
  double r = 0;                      // wheel radius [m], > 0
  std::optional<double> max_torque;  // per-wheel torque limit [N m], > 0 if set

  // Throws std::invalid_argument naming the field, e.g. "m: must be > 0 (got -1)".
  void validate() const;
};

// Agent 1 and agent 2 of the paper's Table I.
RobotParams agent1_params();
RobotParams agent2_params();
// "agent1" / "agent2"; std::nullopt for any other name.
std::optional<RobotParams> builtin_robot(std::string_view name);

}  // namespace testbed::control
