#include "server/api.h"

#include <boost/asio/post.hpp>
#include <charconv>

namespace testbed::server {
namespace {

HttpResponse reply(const CommandResult& r) { return json_response(http_status(r.status), r.body); }

// The {id} of a route, or nullopt (the caller answers 404).
std::optional<int> experiment_id(const HttpRequest& req) {
  const std::string& s = req.params.at("id");
  int id = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), id);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size() || id <= 0) return std::nullopt;
  return id;
}

template <class F>
Handler with_id(F f) {
  return [f](const HttpRequest& req) {
    const auto id = experiment_id(req);
    if (!id) return json_error(404, "no experiment '" + req.params.at("id") + "'");
    return reply(f(*id));
  };
}

}  // namespace

int http_status(CommandStatus s) {
  switch (s) {
    case CommandStatus::kOk:
      return 200;
    case CommandStatus::kCreated:
      return 201;
    case CommandStatus::kInvalid:
      return 400;
    case CommandStatus::kNoSuchExperiment:
      return 404;
    case CommandStatus::kBusy:
    case CommandStatus::kFinished:
    case CommandStatus::kRefusedByDaemon:
    case CommandStatus::kWaitingForDaemons:
    case CommandStatus::kNeedsSimulatedPlants:
      return 409;
    case CommandStatus::kStoreNotRecording:
    case CommandStatus::kStoreFailed:
      return 503;
    case CommandStatus::kStoreError:
      return 500;
  }
  return 500;
}

void add_api_routes(Router& router, Hub& hub, boost::asio::io_context* io,
                    boost::asio::thread_pool* workers) {
  router.add("GET", "/api/robots",
             [&hub](const HttpRequest&) { return json_response(200, hub.robots()); });
  router.add("GET", "/api/udp", [&hub](const HttpRequest&) { return json_response(200, hub.udp_report()); });
  router.add_async("POST", "/api/experiments", [&hub, io, workers](HttpRequest req, HttpReply done) {
    if (req.body.empty()) return done(json_error(400, "the request body must be a scenario (JSON)"));
    if (!workers || !io)
      return hub.create_experiment(req.body, false,
                                   [done](const CommandResult& r) { done(reply(r)); });
    // Parsed on the pool; the hub, which belongs to the io thread, takes the result there.
    boost::asio::post(*workers, [&hub, io, done = std::move(done),
                                 text = std::move(req.body)]() mutable {
      std::optional<scenario::Scenario> sc;
      try {
        sc = scenario::parse_scenario_text(text, "scenario");
      } catch (const scenario::ScenarioError& e) {
        return done(json_response(400, {{"error", e.what()}, {"path", e.path()}, {"detail", e.detail()}}));
      } catch (const std::exception& e) {
        return done(json_error(500, e.what()));
      }
      boost::asio::post(*io, [&hub, done = std::move(done), text = std::move(text),
                              sc = std::move(sc)]() mutable {
        hub.create_experiment(std::move(*sc), false, text,
                              [done](const CommandResult& r) { done(reply(r)); });
      });
    });
  });
  router.add("POST", "/api/experiments/{id}/start",
             with_id([&hub](int id) { return hub.start_experiment(id); }));
  router.add("POST", "/api/experiments/{id}/stop",
             with_id([&hub](int id) { return hub.stop_experiment(id); }));
  router.add("POST", "/api/estop", [&hub](const HttpRequest&) { return reply(hub.estop()); });
}

}  // namespace testbed::server
