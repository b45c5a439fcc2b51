// robot_client/hardware_robot.*: robot files with and without the hardware fields.
#include "robot_client/hardware_robot.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "scenario/scenario.h"

namespace testbed::robot {
namespace {

using nlohmann::json;

json agent1_file() {
  return json::parse(R"({"m": 27, "J": 1.42, "eta": 18.0, "gamma": 9.47, "l": 0.23, "r": 0.101,
                         "max_torque": 12, "ticks_per_rev": 4096, "torque_per_count": 0.001})");
}

std::string error_of(const json& j) {
  try {
    parse_robot_file(j, "robot.json");
  } catch (const scenario::ScenarioError& e) {
    return e.what();
  }
  return "";
}

TEST(HardwareRobot, ParsesThePlantAndTheHardwareFields) {
  const RobotFile f = parse_robot_file(agent1_file(), "robot.json");
  EXPECT_EQ(f.params.m, 27);
  EXPECT_EQ(f.params.r, 0.101);
  EXPECT_EQ(f.params.max_torque, 12.0);
  ASSERT_TRUE(f.hardware);
  EXPECT_EQ(f.hardware->ticks_per_rev, 4096);
  EXPECT_EQ(f.hardware->torque_per_count, 0.001);
  EXPECT_EQ(f.hardware->max_count(f.params), 12000);
}

TEST(HardwareRobot, APlainRobotFileHasNoHardware) {
  json j = agent1_file();
  j.erase("ticks_per_rev");
  j.erase("torque_per_count");
  j.erase("max_torque");
  const RobotFile f = parse_robot_file(j, "robot.json");
  EXPECT_FALSE(f.hardware);
  EXPECT_EQ(f.params.l, 0.23);
}

TEST(HardwareRobot, BadFilesNameTheField) {
  json j = agent1_file();
  j.erase("torque_per_count");
  EXPECT_EQ(error_of(j), "robot.json: torque_per_count: required with ticks_per_rev");
  j = agent1_file();
  j.erase("max_torque");
  EXPECT_EQ(error_of(j), "robot.json: max_torque: required for hardware");
  j = agent1_file();
  j["ticks_per_rev"] = 0;
  EXPECT_EQ(error_of(j), "robot.json: ticks_per_rev: expected a whole number in 1..1000000000");
  j = agent1_file();
  j["ticks_per_rev"] = 10.5;
  EXPECT_NE(error_of(j).find("ticks_per_rev"), std::string::npos);
  j = agent1_file();
  j["torque_per_count"] = -1;
  EXPECT_EQ(error_of(j), "robot.json: torque_per_count: must be > 0");
  j = agent1_file();
  j["torque_per_count"] = 0.0001;  // 12 N m would need 120000 counts
  EXPECT_NE(error_of(j).find("max_torque: max_torque / torque_per_count must be <= 32767"),
            std::string::npos);
  j = agent1_file();
  j["wheels"] = 2;  // unknown keys are still refused, by the plant parser
  EXPECT_EQ(error_of(j), "robot.json: wheels: unknown key");
  j = agent1_file();
  j["m"] = -1;
  EXPECT_EQ(error_of(j), "robot.json: m: must be in 0.01..10000 kg (got -1)");
  EXPECT_EQ(error_of(json::array()), "robot.json: expected an object");
}

TEST(HardwareRobot, ReadsAFile) {
  const auto path =
      std::filesystem::temp_directory_path() / ("hw_robot_" + std::to_string(getpid()) + ".json");
  std::ofstream(path) << agent1_file().dump();
  EXPECT_EQ(read_robot_file(path.string()).hardware->ticks_per_rev, 4096);
  std::filesystem::remove(path);
  try {
    read_robot_file(path.string());
    FAIL();
  } catch (const scenario::ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot read"), std::string::npos);
  }
}

TEST(HardwareRobot, TheShippedFilesParse) {
  for (const char* name : {"hardware/agent1.json", "hardware/agent2.json"}) {
    const RobotFile f = read_robot_file(std::string(TESTBED_SOURCE_DIR) + "/" + name);
    ASSERT_TRUE(f.hardware) << name;
    const control::RobotParams builtin =
        *control::builtin_robot(name == std::string("hardware/agent1.json") ? "agent1" : "agent2");
    EXPECT_EQ(f.params.m, builtin.m) << name;
    EXPECT_EQ(f.params.l, builtin.l) << name;
    EXPECT_EQ(f.params.r, builtin.r) << name;
  }
}

TEST(HardwareRobot, BuiltinBoards) {
  const auto a = builtin_hardware_robot("agent2");
  ASSERT_TRUE(a);
  EXPECT_EQ(a->params.m, 25);
  EXPECT_EQ(a->hardware->ticks_per_rev, 4096);
  EXPECT_FALSE(builtin_hardware_robot("agent9"));
  EXPECT_NO_THROW(a->hardware->validate(a->params));
}

}  // namespace
}  // namespace testbed::robot
