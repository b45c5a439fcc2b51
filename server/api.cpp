#include "server/api.h"

#include <charconv>

namespace testbed::server {
namespace {

HttpResponse reply(const ApiReply& r) { return json_response(r.status, r.body); }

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

void add_api_routes(Router& router, Hub& hub) {
  router.add("GET", "/api/robots", [&hub](const HttpRequest&) { return reply(hub.robots()); });
  router.add("POST", "/api/experiments", [&hub](const HttpRequest& req) {
    if (req.body.empty()) return json_error(400, "the request body must be a scenario (JSON)");
    return reply(hub.create_experiment(req.body));
  });
  router.add("POST", "/api/experiments/{id}/start",
             with_id([&hub](int id) { return hub.start_experiment(id); }));
  router.add("POST", "/api/experiments/{id}/stop",
             with_id([&hub](int id) { return hub.stop_experiment(id); }));
  router.add("POST", "/api/estop", [&hub](const HttpRequest&) { return reply(hub.estop()); });
}

}  // namespace testbed::server
