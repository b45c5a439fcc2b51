#include "control/robot_params.h"

#include <charconv>
#include <stdexcept>
#include <string>

namespace testbed::control {
namespace {

void require(bool ok, const char* field, const char* rule, double got) {
  if (!ok) {
    char buf[32];  // the shortest text that reads back as `got`
    const std::string g(buf, std::to_chars(buf, buf + sizeof buf, got).ptr);
    throw std::invalid_argument(std::string(field) + ": must be " + rule + " (got " + g + ")");
  }
}

}  // namespace

void RobotParams::validate() const {
  // Wide enough for a 20 g swarm robot and a 10 t vehicle; narrow enough that the law's
  // divisions (by m, J, l, r, LX) and products stay finite (docs/scenarios.md, "Bounds").
  require(m >= 0.01 && m <= 1e4, "m", "in 0.01..10000 kg", m);
  require(J >= 1e-6 && J <= 1e4, "J", "in 1e-06..10000 kg m^2", J);
  require(eta >= 0 && eta <= 1e4, "eta", "in 0..10000 kg/s", eta);
  require(gamma >= 0 && gamma <= 1e4, "gamma", "in 0..10000 kg m^2/s", gamma);
  require(l >= 0.005 && l <= 5, "l", "in 0.005..5 m", l);
  require(r >= 0.001 && r <= 2, "r", "in 0.001..2 m", r);
  if (max_torque)
    require(*max_torque >= 0.001 && *max_torque <= 1e4, "max_torque", "in 0.001..10000 N m",
            *max_torque);
  // Motion limits (while rejoining, docs/scenarios.md "Motion limits"): what a lab robot
  // can be asked for, a fast one included.
  require(max_speed >= 0.01 && max_speed <= 20, "max_speed", "in 0.01..20 m/s", max_speed);
  require(max_accel >= 0.01 && max_accel <= 100, "max_accel", "in 0.01..100 m/s^2", max_accel);
  require(max_omega >= 0.01 && max_omega <= 50, "max_omega", "in 0.01..50 rad/s", max_omega);
  require(max_alpha >= 0.01 && max_alpha <= 500, "max_alpha", "in 0.01..500 rad/s^2", max_alpha);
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
