// libFuzzer target: scenario::parse_scenario_text and scenario::parse_robot_params over arbitrary
// text (scenario_checks.h). A scenario::ScenarioError is the expected answer to bad input; a
// finding is anything else: another exception (libFuzzer reports it as a deadly signal),
// a crash, a failed TESTBED_CHECK or a sanitizer report, also while using a scenario that
// parsed. Run by `./testbed fuzz`; a crash it saves becomes a file of
// tests/fuzz/regressions/scenario/.
#include <cstddef>
#include <cstdint>
#include <string>

#include "tests/fuzz/scenario_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  testbed::fuzz::exercise_scenario_text(std::string(reinterpret_cast<const char*>(data), size));
  return 0;
}
