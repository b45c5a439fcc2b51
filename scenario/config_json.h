// The JSON of the configuration a scenario is made of, one pair of functions per type:
// robot parameters (the entries of a scenario's "robots", a robot file, the store's and the
// API's "params"), gains, a follower's keys and an odometry block. to_json writes what
// the parse function reads back; the parse functions validate and throw ScenarioError
// naming `source` and the field. `json j = params;` and `j.get<control::RobotParams>()`
// work too (source "json").
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "control/controller.h"
#include "control/robot_params.h"
#include "scenario/scenario.h"

namespace testbed::scenario {

// {"m", "J", "eta", "gamma", "l", "r", "max_torque", "max_speed", "max_accel", "max_omega",
//  "max_alpha"}; max_torque null when unset.
nlohmann::json to_json(const control::RobotParams& p);
// Every key but the limits is required; unknown keys are refused.
control::RobotParams parse_robot_params(const nlohmann::json& j, const std::string& source);
// A robot file: one robot parameter object.
control::RobotParams load_robot_file(const std::string& path);

nlohmann::json to_json(const control::Gains& g);  // {"Ke", "Kz", "L"}
// `base` with the keys present overridden.
control::Gains parse_gains(const nlohmann::json& j, const std::string& source,
                           const control::Gains& base = {});

// {"offset": [Lxoff, Lyoff], "ly_comp", "ly_derivatives", "gains"}: an agent's keys.
nlohmann::json to_json(const control::FollowerConfig& f);
// Gains not in j are `gains`; unknown keys are refused.
control::FollowerConfig parse_follower(const nlohmann::json& j, const std::string& source,
                                       const control::Gains& gains = {});

// {"ticks_per_rev", "zeta", "noise", "fix_every", "seed"}
nlohmann::json to_json(const OdometrySpec& o);
OdometrySpec parse_odometry(const nlohmann::json& j, const std::string& source);

}  // namespace testbed::scenario

namespace nlohmann {
template <>
struct adl_serializer<testbed::control::RobotParams> {
  static void to_json(json& j, const testbed::control::RobotParams& p) {
    j = testbed::scenario::to_json(p);
  }
  static void from_json(const json& j, testbed::control::RobotParams& p) {
    p = testbed::scenario::parse_robot_params(j, "json");
  }
};
template <>
struct adl_serializer<testbed::control::Gains> {
  static void to_json(json& j, const testbed::control::Gains& g) {
    j = testbed::scenario::to_json(g);
  }
  static void from_json(const json& j, testbed::control::Gains& g) {
    g = testbed::scenario::parse_gains(j, "json");
  }
};
template <>
struct adl_serializer<testbed::control::FollowerConfig> {
  static void to_json(json& j, const testbed::control::FollowerConfig& f) {
    j = testbed::scenario::to_json(f);
  }
  static void from_json(const json& j, testbed::control::FollowerConfig& f) {
    f = testbed::scenario::parse_follower(j, "json");
  }
};
template <>
struct adl_serializer<testbed::scenario::OdometrySpec> {
  static void to_json(json& j, const testbed::scenario::OdometrySpec& o) {
    j = testbed::scenario::to_json(o);
  }
  static void from_json(const json& j, testbed::scenario::OdometrySpec& o) {
    o = testbed::scenario::parse_odometry(j, "json");
  }
};
}  // namespace nlohmann
