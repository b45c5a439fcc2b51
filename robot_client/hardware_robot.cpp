#include "robot_client/hardware_robot.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "scenario/config_json.h"
#include "scenario/scenario.h"

namespace testbed::robot {

using nlohmann::json;

void HardwareSpec::validate(const control::RobotParams& params) const {
  if (ticks_per_rev <= 0)
    throw std::invalid_argument("ticks_per_rev: must be > 0 (got " + std::to_string(ticks_per_rev) +
                                ")");
  if (!(std::isfinite(torque_per_count) && torque_per_count > 0))
    throw std::invalid_argument("torque_per_count: must be > 0");
  if (!params.max_torque) throw std::invalid_argument("max_torque: required for hardware");
  if (*params.max_torque / torque_per_count > 32767)
    throw std::invalid_argument(
        "max_torque: max_torque / torque_per_count must be <= 32767 (a COMMAND is int16)");
  if (max_count(params) < 1) throw std::invalid_argument("max_torque: less than one command count");
}

int HardwareSpec::max_count(const control::RobotParams& params) const {
  return static_cast<int>(std::floor(params.max_torque.value_or(0) / torque_per_count + 1e-9));
}

RobotFile parse_robot_file(const json& j, const std::string& source) {
  if (!j.is_object()) throw scenario::ScenarioError(source, "", "expected an object");
  json plant = j;
  plant.erase("ticks_per_rev");
  plant.erase("torque_per_count");
  RobotFile f;
  f.params = scenario::parse_robot_params(plant, source);
  const bool has_ticks = j.contains("ticks_per_rev"), has_scale = j.contains("torque_per_count");
  if (!has_ticks && !has_scale) return f;
  if (!has_ticks)
    throw scenario::ScenarioError(source, "ticks_per_rev", "required with torque_per_count");
  if (!has_scale)
    throw scenario::ScenarioError(source, "torque_per_count", "required with ticks_per_rev");
  const json& t = j["ticks_per_rev"];
  if (!t.is_number_integer() || t.get<long long>() <= 0 || t.get<long long>() > 1'000'000'000)
    throw scenario::ScenarioError(source, "ticks_per_rev",
                                  "expected a whole number in 1..1000000000");
  const json& s = j["torque_per_count"];
  if (!s.is_number() || !std::isfinite(s.get<double>()))
    throw scenario::ScenarioError(source, "torque_per_count", "expected a number");
  HardwareSpec h{static_cast<int>(t.get<long long>()), s.get<double>()};
  try {
    h.validate(f.params);
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    const auto colon = msg.find(": ");
    throw scenario::ScenarioError(source, msg.substr(0, colon), msg.substr(colon + 2));
  }
  f.hardware = h;
  return f;
}

RobotFile read_robot_file(const std::string& path) {
  errno = 0;
  std::ifstream in(path);
  if (!in)
    throw scenario::ScenarioError(
        path, "", std::string("cannot read: ") + std::strerror(errno ? errno : ENOENT));
  std::stringstream ss;
  ss << in.rdbuf();
  json j;
  try {
    j = json::parse(ss.str());
  } catch (const json::exception& e) {
    throw scenario::ScenarioError(path, "", std::string("invalid JSON: ") + e.what());
  }
  return parse_robot_file(j, path);
}

std::optional<RobotFile> builtin_hardware_robot(const std::string& name) {
  auto p = control::builtin_robot(name);
  if (!p) return std::nullopt;
  RobotFile f;
  f.params = *p;
  f.params.max_torque = 12.0;
  f.hardware = HardwareSpec{4096, 0.001};
  return f;
}

}  // namespace testbed::robot
