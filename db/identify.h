// Identification of a robot's parameters from a stored run (testbed-db identify): the
// samples and stored parameters read from a db::Store, the numerics of identify/identify.h
// applied, and the result as JSON.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "db/store.h"
#include "identify/identify.h"

namespace testbed::db {

using identify::EquationFit;
using identify::Identification;
using identify::IdentifyOptions;
using identify::IdentSample;
using identify::InputHold;
using identify::ParameterEstimate;

// Reads agent `agent` of experiment `e` from the store: u from the logged wheel torques
// and the stored l, r (u1, u2 as logged if the stored parameters lack them), samples
// outside modes running/holding left out, the control period from the stored scenario
// (control_rate, default 100 Hz) unless options set it. Stored m, η, J, γ fill `stored`.
Identification identify_agent(const Store& store, const ExperimentRecord& e,
                              const AgentRecord& agent, IdentifyOptions options);

// {"identified", "message", "samples", "from", "to", "window", "hold", "input",
//  "equations": {"linear": {...}, "angular": {...}}, "parameters": {"m": {...}, ...}};
// estimates of an unidentified equation are null.
nlohmann::json to_json(const Identification& id);

// The robot parameter file (scenario::load_robot_file's format) for the identified robot:
// the stored parameters with m, η, J, γ replaced; a null max_torque is left out.
// Precondition: id.ok().
nlohmann::json identified_robot(const Identification& id, const std::string& stored_params);

}  // namespace testbed::db
