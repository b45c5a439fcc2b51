#include "server/store_api.h"

#include <boost/asio/post.hpp>
#include <charconv>
#include <cmath>
#include <memory>
#include <optional>

#include "db/export.h"
#include "db/stats.h"
#include "server/scenario_api.h"
#include "server/store_policy.h"

namespace testbed::server {
namespace {

namespace asio = boost::asio;
using nlohmann::json;

// This worker thread's read-only connection to the store; it follows the file when the
// writer has re-created it (a store file deleted under the server).
const db::Store& reader(const std::string& path) {
  thread_local std::optional<db::Store> store;
  thread_local std::string opened;
  if (!store || opened != path) {
    store.emplace(db::Store::open(path, db::Store::Mode::kReadOnly));
    opened = path;
  }
  store->follow_file();
  return *store;
}

std::optional<std::int64_t> to_int(const std::string& s, std::int64_t lo, std::int64_t hi) {
  std::int64_t v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size() || v < lo || v > hi) return std::nullopt;
  return v;
}

std::optional<double> to_double(const std::string& s) {
  double v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

json record_json(const db::ExperimentRecord& e) {
  return {{"id", e.id},
          {"name", e.name},
          {"kind", e.kind},
          {"status", e.status},
          {"stop_reason", e.stop_reason},
          {"created", iso8601(e.created)},
          {"started", iso8601(e.started)},
          {"ended", iso8601(e.ended)},
          {"duration", e.duration},
          {"time_scale", e.time_scale},
          {"software_version", e.software_version},
          {"git_commit", e.git_commit},
          {"notes", e.notes},
          {"tags", e.tags}};
}

json agents_json(const std::vector<db::AgentRecord>& agents) {
  json out = json::array();
  for (const auto& a : agents)
    out.push_back({{"id", a.agent}, {"daemon", a.daemon}, {"plant", a.plant}, {"robot", a.robot},
                   {"leader", a.leader}, {"offset", {a.lx_off, a.ly_off}}, {"ly_comp", a.ly_comp},
                   {"gains", json::parse(a.gains, nullptr, false)},
                   {"params", json::parse(a.params, nullptr, false)}});
  return out;
}

// Runs `work` on the pool; its reply (or a DbError as 500) goes to `reply`.
template <class Work>
void on_pool(StoreApi& api, HttpReply reply, Work work) {
  asio::post(api.pool, [&api, reply = std::move(reply), work = std::move(work)]() mutable {
    try {
      work(reader(api.db_path), reply);
    } catch (const db::DbError& e) {
      reply(json_error(500, std::string("store: ") + e.what()));
    }
  });
}

std::optional<std::int64_t> path_id(const HttpRequest& req) {
  return to_int(req.params.at("id"), 1, std::numeric_limits<int>::max());
}

HttpResponse no_experiment(const HttpRequest& req) {
  return json_error(404, "no experiment '" + req.params.at("id") + "'");
}

void list(StoreApi& api, HttpRequest req, HttpReply reply) {
  std::int64_t limit = 50, offset = 0;
  if (auto it = req.query.find("limit"); it != req.query.end()) {
    const auto v = to_int(it->second, 1, 1000);
    if (!v) return reply(json_error(400, "limit: expected a whole number in 1..1000"));
    limit = *v;
  }
  if (auto it = req.query.find("offset"); it != req.query.end()) {
    const auto v = to_int(it->second, 0, std::numeric_limits<int>::max());
    if (!v) return reply(json_error(400, "offset: expected a whole number >= 0"));
    offset = *v;
  }
  on_pool(api, std::move(reply), [&api, limit, offset](const db::Store& s, HttpReply& reply) {
    json list = json::array();
    for (const auto& e : s.experiments(static_cast<int>(limit), static_cast<int>(offset))) {
      json j = record_json(e);
      j["agents"] = s.agents(e.id).size();
      list.push_back(j);
    }
    const std::int64_t total = s.count_experiments();
    // The hub knows the live state of its own experiments better than the store does.
    asio::post(api.io, [&api, list = std::move(list), total, limit, offset, reply]() mutable {
      for (auto& j : list) {
        const int id = j["id"].get<int>();
        if (!api.hub.has_experiment(id)) continue;
        const json live = api.hub.experiment(id).body;
        for (const char* k : {"status", "stop_reason", "started", "ended"}) j[k] = live[k];
        j["t"] = live["t"];
        if (j["agents"] == 0) j["agents"] = live["agents"].size();
      }
      reply(json_response(200, {{"experiments", list}, {"total", total}, {"limit", limit}, {"offset", offset}}));
    });
  });
}

void show(StoreApi& api, HttpRequest req, HttpReply reply) {
  const auto id = path_id(req);
  if (!id) return reply(no_experiment(req));
  on_pool(api, std::move(reply), [&api, id = *id, req](const db::Store& s, HttpReply& reply) {
    const auto rec = s.experiment(id);
    json stored = rec ? record_json(*rec) : json();
    if (rec) stored["agents"] = agents_json(s.agents(id));
    asio::post(api.io, [&api, id, stored = std::move(stored), reply, req]() mutable {
      if (api.hub.has_experiment(static_cast<int>(id))) {
        json live = api.hub.experiment(static_cast<int>(id)).body;
        if (stored.is_object()) {
          for (const char* k : {"kind", "notes", "tags", "software_version", "git_commit"}) live[k] = stored[k];
        }
        live["live"] = true;
        return reply(json_response(200, live));
      }
      if (stored.is_null()) return reply(no_experiment(req));
      stored["live"] = false;
      reply(json_response(200, stored));
    });
  });
}

void samples(StoreApi& api, HttpRequest req, HttpReply reply) {
  const auto id = path_id(req);
  if (!id) return reply(no_experiment(req));
  db::SampleFilter f;
  db::ExportFormat format = db::ExportFormat::kJson;
  for (const auto& [k, v] : req.query) {
    if (k == "agent") f.agent = v;
    else if (k == "from" || k == "to") {
      const auto t = to_double(v);
      if (!t) return reply(json_error(400, k + ": expected a number of seconds (got '" + v + "')"));
      (k == "from" ? f.from : f.to) = *t;
    } else if (k == "format") {
      if (!db::parse_export_format(v, format)) return reply(json_error(400, "format: expected csv or json (got '" + v + "')"));
    } else {
      return reply(json_error(400, "unknown parameter '" + k + "' (agent, from, to, format)"));
    }
  }
  if (f.from && f.to && *f.from > *f.to) return reply(json_error(400, "from must not be after to"));
  on_pool(api, std::move(reply), [&api, id = *id, f, format, req](const db::Store& s, HttpReply& reply) {
    if (!s.experiment(id)) return reply(no_experiment(req));
    if (f.agent) {
      bool known = false;
      for (const auto& a : s.agents(id)) known |= a.agent == *f.agent;
      if (!known) return reply(json_error(404, "experiment " + std::to_string(id) + " has no agent '" + *f.agent + "'"));
    }
    // The generator owns its own connection and cursor, opened on its first call (on the
    // pool), so a long export holds no worker's shared connection.
    struct Gen {
      std::string path;
      std::int64_t id;
      db::SampleFilter f;
      db::ExportFormat format;
      std::optional<db::Store> store;
      std::optional<db::SampleExporter> ex;
    };
    auto g = std::make_shared<Gen>(Gen{api.db_path, id, f, format, {}, {}});
    HttpResponse r;
    r.content_type = format == db::ExportFormat::kCsv ? "text/csv; charset=utf-8" : "application/json";
    if (format == db::ExportFormat::kCsv)
      r.headers.push_back({"Content-Disposition", "attachment; filename=\"experiment-" + std::to_string(id) +
                                                      (f.agent ? "-" + *f.agent : "") + ".csv\""});
    r.stream = [g](std::string& chunk) {
      if (!g->ex) {
        g->store.emplace(db::Store::open(g->path, db::Store::Mode::kReadOnly));
        g->ex.emplace(g->store->samples(g->id, g->f), g->format);
      }
      return g->ex->next(chunk);
    };
    reply(std::move(r));
  });
}

void events(StoreApi& api, HttpRequest req, HttpReply reply) {
  const auto id = path_id(req);
  if (!id) return reply(no_experiment(req));
  on_pool(api, std::move(reply), [id = *id, req](const db::Store& s, HttpReply& reply) {
    if (!s.experiment(id)) return reply(no_experiment(req));
    json out = json::array();
    for (const auto& e : s.events(id))
      out.push_back({{"t", e.t}, {"wall", iso8601(e.wall)}, {"agent", e.agent ? json(*e.agent) : json()},
                     {"kind", e.kind}, {"detail", json::parse(e.detail, nullptr, false)}});
    reply(json_response(200, out));
  });
}

void stats(StoreApi& api, HttpRequest req, HttpReply reply) {
  const auto id = path_id(req);
  if (!id) return reply(no_experiment(req));
  on_pool(api, std::move(reply), [id = *id, req](const db::Store& s, HttpReply& reply) {
    const json st = db::experiment_stats(s, id);
    if (st.is_null()) return reply(no_experiment(req));
    reply(json_response(200, st));
  });
}

void patch(StoreApi& api, HttpRequest req, HttpReply reply) {
  const auto id = path_id(req);
  if (!id) return reply(no_experiment(req));
  const json body = json::parse(req.body, nullptr, false);
  if (!body.is_object()) return reply(json_error(400, "the body must be a JSON object {\"notes\": ..., \"tags\": [...]}"));
  db::AnnotationUpdate u;
  u.id = *id;
  for (const auto& [k, v] : body.items()) {
    if (k == "notes") {
      if (!v.is_string()) return reply(json_error(400, "notes: expected a string"));
      if (v.get<std::string>().size() > 65536) return reply(json_error(400, "notes: at most 65536 bytes"));
      u.notes = v.get<std::string>();
    } else if (k == "tags") {
      if (!v.is_array()) return reply(json_error(400, "tags: expected an array of strings"));
      std::vector<std::string> tags;
      for (const auto& t : v) {
        if (!t.is_string() || t.get<std::string>().empty() || t.get<std::string>().size() > 64)
          return reply(json_error(400, "tags: expected an array of strings of 1 to 64 bytes"));
        tags.push_back(t.get<std::string>());
      }
      u.tags = std::move(tags);
    } else {
      return reply(json_error(400, "unknown key '" + k + "': only notes and tags can be edited"));
    }
  }
  if (!u.notes && !u.tags) return reply(json_error(400, "nothing to change: give notes and/or tags"));
  u.done = [&api, id = *id, reply, req](const db::WriteOutcome& o) {
    using R = db::WriteOutcome::Result;
    switch (o.result) {
      case R::kOk: break;
      case R::kNotFound: return reply(no_experiment(req));
      case R::kDiskFull: return reply(json_error(507, "not saved: the store's disk is full (" + o.error + ")"));
      case R::kStoreFailed: return reply(json_error(503, "not saved: the store cannot write (" + o.error + ")"));
      case R::kRefused: return reply(json_error(500, "not saved: " + o.error));
    }
    on_pool(api, reply, [id](const db::Store& s, HttpReply& reply) {
      const auto rec = s.experiment(id);
      reply(json_response(200, {{"id", id}, {"notes", rec->notes}, {"tags", rec->tags}}));
    });
  };
  api.writer.push(std::move(u));
}

// The scenario an experiment ran, as it was given (JSON).
void scenario(StoreApi& api, HttpRequest req, HttpReply reply) {
  const auto id = path_id(req);
  if (!id) return reply(no_experiment(req));
  on_pool(api, std::move(reply), [id = *id, req](const db::Store& s, HttpReply& reply) {
    const auto rec = s.experiment(id);
    if (!rec) return reply(no_experiment(req));
    const json j = json::parse(rec->scenario, nullptr, false);
    if (j.is_discarded()) return reply(json_error(500, "experiment " + std::to_string(id) + ": its stored scenario is not JSON"));
    reply(json_response(200, j));
  });
}

// The reference path of the scenario an experiment ran.
void reference(StoreApi& api, HttpRequest req, HttpReply reply) {
  const auto id = path_id(req);
  if (!id) return reply(no_experiment(req));
  HttpResponse error;
  const auto points = reference_points(req, error);
  if (!points) return reply(std::move(error));
  on_pool(api, std::move(reply), [id = *id, req, points = *points](const db::Store& s, HttpReply& reply) {
    const auto rec = s.experiment(id);
    if (!rec) return reply(no_experiment(req));
    try {
      reply(json_response(
          200, reference_path(scenario::parse_scenario_text(rec->scenario, "scenario"), points)));
    } catch (const scenario::ScenarioError& e) {
      reply(json_error(500, "experiment " + std::to_string(id) + ": its stored scenario does not parse: " + e.what()));
    }
  });
}

}  // namespace

void add_store_routes(Router& router, StoreApi& api) {
  router.add("GET", "/api/store", [&api](const HttpRequest&) {
    json j = store_health_json(api.writer.health());
    j["path"] = api.db_path;
    return json_response(200, j);
  });
  router.add_async("GET", "/api/experiments", [&api](HttpRequest r, HttpReply rep) { list(api, std::move(r), std::move(rep)); });
  router.add_async("GET", "/api/experiments/{id}", [&api](HttpRequest r, HttpReply rep) { show(api, std::move(r), std::move(rep)); });
  router.add_async("PATCH", "/api/experiments/{id}", [&api](HttpRequest r, HttpReply rep) { patch(api, std::move(r), std::move(rep)); });
  router.add_async("GET", "/api/experiments/{id}/samples", [&api](HttpRequest r, HttpReply rep) { samples(api, std::move(r), std::move(rep)); });
  router.add_async("GET", "/api/experiments/{id}/events", [&api](HttpRequest r, HttpReply rep) { events(api, std::move(r), std::move(rep)); });
  router.add_async("GET", "/api/experiments/{id}/stats", [&api](HttpRequest r, HttpReply rep) { stats(api, std::move(r), std::move(rep)); });
  router.add_async("GET", "/api/experiments/{id}/scenario", [&api](HttpRequest r, HttpReply rep) { scenario(api, std::move(r), std::move(rep)); });
  router.add_async("GET", "/api/experiments/{id}/reference", [&api](HttpRequest r, HttpReply rep) { reference(api, std::move(r), std::move(rep)); });
}

}  // namespace testbed::server
