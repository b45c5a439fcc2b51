// Replays fuzz_scenario_parser's inputs under the normal build: every seed of
// tests/fuzz/corpus/scenario/ and every saved finding of tests/fuzz/regressions/scenario/
// goes through the same calls as the fuzzer (tests/fuzz/scenario_checks.h): a
// ScenarioError is fine, any other exception fails. A crash the fuzzer finds becomes a
// test by adding its input file to regressions/ (see docs/reliability.md, "Fuzzing").
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "scenario/config_json.h"
#include "scenario/scenario.h"
#include "tests/fuzz/corpus_files.h"
#include "tests/fuzz/scenario_checks.h"

namespace testbed::scenario {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> files_in(const std::string& folder) {
  return fuzz::files_in(folder, TESTBED_SOURCE_DIR);
}

std::string text_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(FuzzRegression, EveryScenarioFindingIsHandled) {
  for (const fs::path& p : files_in("tests/fuzz/regressions/scenario"))
    EXPECT_NO_THROW(fuzz::exercise_scenario_text(text_of(p))) << p;
}

// The seeds: the broken_* files are refused, the others parse (so the fuzzer starts from
// valid scenarios of every reference type).
TEST(FuzzRegression, ScenarioSeedsParseAsTheirNamesSay) {
  for (const fs::path& p : files_in("tests/fuzz/corpus/scenario")) {
    const std::string name = p.filename().string();
    if (name == "robot_params.json") {
      EXPECT_NO_THROW(load_robot_file(p.string())) << p;
      continue;
    }
    bool parsed = false;
    EXPECT_NO_THROW(parsed = fuzz::exercise_scenario_text(text_of(p))) << p;
    EXPECT_EQ(parsed, !name.starts_with("broken_")) << p;
  }
}

// The finding of tests/fuzz/regressions/scenario/waypoints_singular_spline.json: waypoint
// times so close that the spline's system is singular were accepted by the parser and
// only refused when the experiment built its trajectory (a 500 from the API, an uncaught
// exception in testbed-sim). The parser now refuses them, at the points.
TEST(FuzzRegression, WaypointsWhoseSplineIsSingularAreAScenarioError) {
  const std::string text =
      text_of(std::string(TESTBED_SOURCE_DIR) +
              "/tests/fuzz/regressions/scenario/waypoints_singular_spline.json");
  try {
    parse_scenario_text(text, "w.json");
    FAIL() << "accepted";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.path(), "reference.points");
    EXPECT_NE(e.detail().find("singular"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace testbed::scenario
