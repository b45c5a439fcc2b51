#include "control/robot_params.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace testbed::control {
namespace {

void require(bool ok, const char* field, const char* rule, double got) {
  if (!ok) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", got);
    throw std::invalid_argument(std::string(field) + ": must be " + rule + " (got " + buf + ")");
  }
}

}  // namespace

void RobotParams::validate() const {
  require(std::isfinite(m) && m > 0, "m", "> 0", m);
  require(std::isfinite(J) && J > 0, "J", "> 0", J);
  require(std::isfinite(eta) && eta >= 0, "eta", ">= 0", eta);
  require(std::isfinite(gamma) && gamma >= 0, "gamma", ">= 0", gamma);
  require(std::isfinite(l) && l > 0, "l", "> 0", l);
  require(std::isfinite(r) && r > 0, "r", "> 0", r);
  if (max_torque)
    require(std::isfinite(*max_torque) && *max_torque > 0, "max_torque", "> 0", *max_torque);
  require(std::isfinite(max_speed) && max_speed > 0, "max_speed", "> 0", max_speed);
  require(std::isfinite(max_accel) && max_accel > 0, "max_accel", "> 0", max_accel);
  require(std::isfinite(max_omega) && max_omega > 0, "max_omega", "> 0", max_omega);
  require(std::isfinite(max_alpha) && max_alpha > 0, "max_alpha", "> 0", max_alpha);
}

RobotParams agent1_params() {
  return {.m = 27,
          .J = 1.42,
          .eta = 18.0,
          .gamma = 9.47,
          .l = 0.23,
          .r = 0.101,
          .max_torque = std::nullopt};
}
RobotParams agent2_params() {
  return {.m = 25,
          .J = 1.03,
          .eta = 13.37,
          .gamma = 5.51,
          .l = 0.203,
          .r = 0.10,
          .max_torque = std::nullopt};
}

std::optional<RobotParams> builtin_robot(std::string_view name) {
  if (name == "agent1") return agent1_params();
  if (name == "agent2") return agent2_params();
  return std::nullopt;
}

}  // namespace testbed::control
