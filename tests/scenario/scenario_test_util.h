// The base scenario of the scenario tests and the edits they make to it.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scenario/scenario.h"

namespace testbed::scenario::test {

using nlohmann::json;

// A valid scenario touching every section; the error cases mutate it.
inline const char* const kBase = R"({
  "name": "base",
  "duration": 10,
  "control_rate": 100,
  "log_rate": 50,
  "gains": {"Ke": 2},
  "robots": {"small": {"m": 4.2, "J": 0.06, "eta": 2.5, "gamma": 0.4, "l": 0.08, "r": 0.035,
                       "max_torque": 1.2}},
  "reference": {"type": "circle", "speed": 0.5, "turn_rate": 0.1},
  "agents": [
    {"id": "a1", "robot": "agent1", "leader": "reference", "start": [0, 0, 90],
     "offset": [0.5, 0.8], "ly_comp": "smooth"},
    {"id": "a2", "robot": "small", "leader": "a1", "start": [1, 2, -45], "gains": {"Kz": 12},
     "odometry": {"ticks_per_rev": 2048, "zeta": 1e-4, "fix_every": 100, "seed": 7}}
  ]
})";

// References that replace the base's circle.
inline const char* const kLemniscate = R"({"type": "lemniscate", "a": 10, "c": 0.1})";
inline const char* const kCorner = R"({"type": "corner", "in_heading": 0, "out_heading": 90,
                                        "t_corner": 4})";

inline json base() { return json::parse(kBase); }

// One change to the base document: set the value at a JSON pointer, or remove it.
struct Edit {
  std::string pointer;
  std::string value;  // JSON text; "DELETE" removes the member
};

inline json edited(const std::vector<Edit>& edits) {
  json j = base();
  for (const Edit& e : edits) {
    const json::json_pointer p(e.pointer);
    if (e.value != "DELETE") {
      j[p] = json::parse(e.value);
    } else {
      j[p.parent_pointer()].erase(p.back());
    }
  }
  return j;
}

inline std::string error_of(const json& j) {
  try {
    parse_scenario(j, "s.json");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "(no error)";
}

inline std::string text_error_of(const std::string& text) {
  try {
    parse_scenario_text(text, "s.json");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace testbed::scenario::test
