// A robot parameter file with the fields a real robot (or the board emulator) needs besides
// its plant: {"m", "J", "eta", "gamma", "l", "r", "max_torque", "ticks_per_rev",
// "torque_per_count"} (docs/hardware.md). The plant fields are parsed by
// scenario::parse_robot_params, unchanged; the two hardware fields are optional in the file and
// required for a serial drive.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "control/robot_params.h"

namespace testbed::robot {

struct HardwareSpec {
  int ticks_per_rev = 0;        // encoder counts per wheel revolution (after quadrature), > 0
  double torque_per_count = 0;  // wheel torque of one COMMAND count [N m], > 0

  // With the plant's limit: max_torque is required, and ±max_torque / torque_per_count must
  // fit a COMMAND's int16. Throws std::invalid_argument naming the field.
  void validate(const control::RobotParams& params) const;
  // The largest command [counts]: floor(max_torque / torque_per_count).
  int max_count(const control::RobotParams& params) const;
};

struct RobotFile {
  control::RobotParams params;
  std::optional<HardwareSpec> hardware;  // both hardware fields present (validated), or neither
};

// Errors are scenario::ScenarioError naming the source and the field.
RobotFile parse_robot_file(const nlohmann::json& j, const std::string& source);
RobotFile read_robot_file(const std::string& path);

// The paper's agent 1 or 2 on the board emulator's default interface: 4096 ticks/rev,
// 1 mN m per count, a 12 N m limit (above the experiments' peak of 9.3 N m). nullopt for
// other names.
std::optional<RobotFile> builtin_hardware_robot(const std::string& name);

}  // namespace testbed::robot
