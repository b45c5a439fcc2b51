// Limits on a robot's motion (RobotParams::max_speed, max_accel, max_omega, max_alpha),
// applied to the body inputs a law asks for. Pure; no allocation.
#pragma once

#include "control/plant.h"
#include "control/robot_params.h"

namespace testbed::control {

struct LimitedInputs {
  BodyInputs u;          // the inputs to apply
  bool limited = false;  // u differs from the one asked for
};

// The inputs nearest to `u` (each of u1, u2 on its own) under which, at speeds (v, ω), the
// accelerations stay within ±max_accel and ±max_alpha and one period dt [s] at them keeps
// |v| <= max_speed and |ω| <= max_omega; a robot already faster than a limit is slowed at
// the largest acceleration allowed. dt > 0.
LimitedInputs limit_motion(const RobotParams& p, double v, double omega, const BodyInputs& u,
                           double dt);

}  // namespace testbed::control
