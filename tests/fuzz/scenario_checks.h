// What fuzz_scenario_parser does with one input, shared with its regression test
// (tests/scenario/fuzz_regression_test.cpp) so a saved crash replays the same calls.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "scenario/config_json.h"
#include "scenario/scenario.h"

namespace testbed::fuzz {

// Parses `text` as a scenario and as a robot parameter object. A scenario::ScenarioError is
// the right answer to bad input and is caught here; anything else escapes (or crashes),
// and that is a finding. A scenario that parses must also be usable as the server and the
// simulator use it: its evaluation order, and its reference sampled over the run.
// Returns whether the text parsed as a scenario.
inline bool exercise_scenario_text(const std::string& text) {
  bool parsed = false;
  try {
    const scenario::Scenario s = scenario::parse_scenario_text(text, "fuzz.json");
    parsed = true;
    (void)s.evaluation_order();
    const auto trajectory = scenario::make_trajectory(s.reference);
    for (int k = 0; k <= 4; ++k) (void)trajectory->sample(s.duration * k / 4);
  } catch (const scenario::ScenarioError&) {
    if (parsed) throw;  // the parser accepted what its own users refuse
  }
  // A robot file: its JSON syntax is not the parser's to check (load_robot_file does).
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_discarded()) {
    try {
      (void)scenario::parse_robot_params(j, "fuzz.json");
    } catch (const scenario::ScenarioError&) {
    }
  }
  return parsed;
}

}  // namespace testbed::fuzz
