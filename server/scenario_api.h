// The scenario routes the dashboard's control view uses: the scenario files of a folder,
// checking a scenario without creating an experiment, and the reference path of a
// scenario (to draw it). They parse small JSON documents and run on the io thread.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>

#include "server/http_server.h"
#include "sim/scenario.h"

namespace testbed::server {

// The reference trajectory pd(t) of `scenario` at `points` instants spread evenly over
// [0, duration]: {"t": [...], "x": [...], "y": [...]} [s, m]. points in [2, 20000].
nlohmann::json reference_path(const sim::Scenario& scenario, int points);

// The `points` query parameter of a reference route (default 1000), or nullopt with the
// 400 answer in `error`.
std::optional<int> reference_points(const HttpRequest& request, HttpResponse& error);

// The 400 answer for a scenario that does not parse: {"error", "path", "detail"}.
HttpResponse scenario_error(const sim::ScenarioError& e);

// Adds GET /api/scenarios (the *.json files of `dir`, with name, title, agents, duration
// and reference type; a file that does not parse is listed with its error),
// GET /api/scenarios/{name} (the file's JSON), POST /api/scenarios/check (200 with a
// summary and "ok": true, or "ok": false with the error, path and detail that
// POST /api/experiments would answer with 400) and POST /api/scenarios/reference.
void add_scenario_routes(Router& router, std::filesystem::path dir);

}  // namespace testbed::server
