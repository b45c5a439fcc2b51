// The JSON of robot parameters, gains, followers and odometry: what to_json writes the
// parse functions read back, and they refuse what the scenario parser refuses.
#include "scenario/config_json.h"

#include <gtest/gtest.h>

#include <string>

namespace testbed::scenario {
namespace {

using nlohmann::json;

std::string error_of(const auto& parse) {
  try {
    parse();
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ConfigJson, RobotParamsRoundTrip) {
  control::RobotParams p = *control::builtin_robot("agent1");
  p.max_torque = 2.5;
  p.max_speed = 0.7;
  const json j = to_json(p);
  EXPECT_EQ(j.at("max_torque"), 2.5);
  const control::RobotParams back = parse_robot_params(j, "p.json");
  EXPECT_EQ(to_json(back), j);
  EXPECT_EQ(json(p), j);  // adl_serializer: the same pair
  EXPECT_EQ(to_json(j.get<control::RobotParams>()), j);
}

TEST(ConfigJson, UnsetMaxTorqueIsNullAndReadsBack) {
  const control::RobotParams p = *control::builtin_robot("agent2");
  ASSERT_FALSE(p.max_torque);
  const json j = to_json(p);
  EXPECT_TRUE(j.at("max_torque").is_null());
  EXPECT_FALSE(parse_robot_params(j, "p.json").max_torque);
  EXPECT_EQ(j.size(), 11u);  // m J eta gamma l r, max_torque, and the four motion limits
}

TEST(ConfigJson, RobotParamsErrorsNameTheSourceAndField) {
  json j = to_json(*control::builtin_robot("agent1"));
  j["wheels"] = 2;
  EXPECT_EQ(error_of([&] { parse_robot_params(j, "r.json"); }), "r.json: wheels: unknown key");
  j.erase("wheels");
  j.erase("m");
  EXPECT_EQ(error_of([&] { parse_robot_params(j, "r.json"); }), "r.json: m: required");
  j["m"] = "heavy";
  EXPECT_EQ(error_of([&] { parse_robot_params(j, "r.json"); }), "r.json: m: expected a number");
}

TEST(ConfigJson, GainsRoundTripAndOverrideABase) {
  const control::Gains g{2.0, 12.0, 0.1};
  EXPECT_EQ(to_json(g), json::parse(R"({"Ke": 2.0, "Kz": 12.0, "L": 0.1})"));
  const control::Gains back = parse_gains(to_json(g), "g");
  EXPECT_EQ(back.Ke, 2.0);
  EXPECT_EQ(back.Kz, 12.0);
  EXPECT_EQ(back.L, 0.1);
  const control::Gains merged = parse_gains(json{{"Kz", 3}}, "g", g);
  EXPECT_EQ(merged.Ke, 2.0);
  EXPECT_EQ(merged.Kz, 3.0);
  EXPECT_EQ(error_of([] { parse_gains(json{{"Ke", 0}}, "g"); }).rfind("g: Ke: ", 0), 0u);
}

TEST(ConfigJson, FollowerRoundTrip) {
  control::FollowerConfig f;
  f.lx_off = 0.5;
  f.ly_off = -0.8;
  f.ly_comp = control::LyCompMode::kSmooth;
  f.gains.Ke = 2;
  const json j = to_json(f);
  EXPECT_EQ(j.at("ly_comp"), "smooth");
  EXPECT_EQ(j.at("offset"), json::array({0.5, -0.8}));
  const control::FollowerConfig back = parse_follower(j, "f");
  EXPECT_EQ(to_json(back), j);
  EXPECT_EQ(error_of([] {
              parse_follower(json{{"leader", "a1"}}, "f");
            }),
            "f: leader: unknown key");
}

TEST(ConfigJson, OdometryRoundTrip) {
  OdometrySpec o;
  o.encoder = {2048, 1e-4, 0, 7};
  o.fix_every = 100;
  const json j = to_json(o);
  const OdometrySpec back = parse_odometry(j, "o");
  EXPECT_EQ(back.encoder.ticks_per_rev, 2048);
  EXPECT_EQ(back.encoder.seed, 7u);
  EXPECT_EQ(back.fix_every, 100);
  EXPECT_EQ(to_json(back), j);
  EXPECT_EQ(error_of([] {
              parse_odometry(json{{"fix_every", -1}}, "o");
            }),
            "o: fix_every: must be in 0..2147483647 (got -1)");
}

}  // namespace
}  // namespace testbed::scenario
