// control::RobotParams on the wire (HELLO, ASSIGN), and back. max_torque travels as 0
// for "no limit".
#pragma once

#include <optional>

#include "control/robot_params.h"
#include "protocol/messages.h"

namespace testbed::protocol {

inline WireRobotParams to_wire(const control::RobotParams& p) {
  return {p.m,         p.J,         p.eta,       p.gamma,     p.l,        p.r,
          p.max_torque.value_or(0.0), p.max_speed, p.max_accel, p.max_omega, p.max_alpha};
}

inline control::RobotParams from_wire(const WireRobotParams& w) {
  control::RobotParams p{w.m, w.J, w.eta, w.gamma, w.l, w.r, std::nullopt};
  if (w.max_torque > 0) p.max_torque = w.max_torque;
  p.max_speed = w.max_speed, p.max_accel = w.max_accel;
  p.max_omega = w.max_omega, p.max_alpha = w.max_alpha;
  return p;
}

}  // namespace testbed::protocol
