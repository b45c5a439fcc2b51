// The scenario routes the dashboard's control view uses: the scenario files of a folder,
// checking a scenario without creating an experiment, and the reference path of a
// scenario (to draw it). Parsing a body (up to the 1 MiB limit) and sampling a reference
// run on the worker pool when one is given, so that the io thread, which also streams
// the REFERENCE to the robots, is never held by a request.
#pragma once

#include <boost/asio/thread_pool.hpp>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>

#include "scenario/scenario.h"
#include "server/http_server.h"

namespace testbed::server {

// The reference trajectory pd(t) of `scenario` at `points` instants spread evenly over
// [0, duration]: {"t": [...], "x": [...], "y": [...]} [s, m]. points in [2, 20000].
nlohmann::json reference_path(const scenario::Scenario& scenario, int points);

// The `points` query parameter of a reference route (default 1000), or nullopt with the
// 400 answer in `error`.
std::optional<int> reference_points(const HttpRequest& request, HttpResponse& error);

// The 400 answer for a scenario that does not parse: {"error", "path", "detail"}.
HttpResponse scenario_error(const scenario::ScenarioError& e);

// Adds GET /api/scenarios (the *.json files of `dir`, with name, title, agents, duration
// and reference type; a file that does not parse is listed with its error),
// GET /api/scenarios/{name} (the file's JSON), POST /api/scenarios/check (200 with a
// summary and "ok": true, or "ok": false with the error, path and detail that
// POST /api/experiments would answer with 400) and POST /api/scenarios/reference.
// `workers` runs the POST routes' parsing (inline on the io thread when null); it must
// outlive the router.
void add_scenario_routes(Router& router, std::filesystem::path dir,
                         boost::asio::thread_pool* workers = nullptr);

// Runs `work` on `workers` (inline when null) and replies with what it returns; an
// exception it throws is a 500 with its message.
void reply_from_pool(boost::asio::thread_pool* workers, HttpReply reply,
                     std::function<HttpResponse()> work);

}  // namespace testbed::server
