#include "server/scenario_api.h"

#include <boost/asio/post.hpp>
#include <algorithm>
#include <charconv>
#include <fstream>
#include <sstream>
#include <vector>

namespace testbed::server {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// A scenario name as the routes take it: the file name without ".json", nothing that
// could leave the folder.
bool valid_name(const std::string& name) {
  if (name.empty() || name.size() > 128 || name.front() == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-' || c == '.';
  });
}

std::string read_all(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

json summary(const scenario::Scenario& sc) {
  json agents = json::array();
  for (const auto& a : sc.agents) agents.push_back(a.id);
  return {{"title", sc.name},
          {"duration", sc.duration},
          {"agents", agents},
          {"reference", sc.source_json.at("reference").value("type", "")}};
}

}  // namespace

json reference_path(const scenario::Scenario& scenario, int points) {
  const auto trajectory = scenario::make_trajectory(scenario.reference);
  json t = json::array(), x = json::array(), y = json::array();
  for (int k = 0; k < points; ++k) {
    const double tk = scenario.duration * k / (points - 1);
    const auto s = trajectory->sample(tk);
    t.push_back(tk);
    x.push_back(s.p.x());
    y.push_back(s.p.y());
  }
  return {{"t", std::move(t)}, {"x", std::move(x)}, {"y", std::move(y)}};
}

std::optional<int> reference_points(const HttpRequest& request, HttpResponse& error) {
  int points = 1000;
  for (const auto& [k, v] : request.query) {
    if (k != "points") {
      error = json_error(400, "unknown parameter '" + k + "' (points)");
      return std::nullopt;
    }
    const auto r = std::from_chars(v.data(), v.data() + v.size(), points);
    if (r.ec != std::errc() || r.ptr != v.data() + v.size() || points < 2 || points > 20000) {
      error = json_error(400, "points: expected an integer in [2, 20000] (got '" + v + "')");
      return std::nullopt;
    }
  }
  return points;
}

HttpResponse scenario_error(const scenario::ScenarioError& e) {
  return json_response(400, {{"error", e.what()}, {"path", e.path()}, {"detail", e.detail()}});
}

void reply_from_pool(boost::asio::thread_pool* workers, HttpReply reply,
                     std::function<HttpResponse()> work) {
  auto run = [reply = std::move(reply), work = std::move(work)] {
    try {
      reply(work());
    } catch (const std::exception& e) {
      reply(json_error(500, e.what()));
    }
  };
  if (workers)
    boost::asio::post(*workers, std::move(run));
  else
    run();
}

void add_scenario_routes(Router& router, fs::path dir, boost::asio::thread_pool* workers) {
  router.add("GET", "/api/scenarios", [dir](const HttpRequest&) {
    std::vector<fs::path> files;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec))
      if (entry.is_regular_file() && entry.path().extension() == ".json" &&
          valid_name(entry.path().stem().string()))
        files.push_back(entry.path());
    if (ec) return json_error(500, "cannot read the scenario folder " + dir.string() + ": " + ec.message());
    std::sort(files.begin(), files.end());
    json list = json::array();
    for (const auto& f : files) {
      json item = {{"name", f.stem().string()}, {"file", f.filename().string()}};
      try {
        const json s = summary(scenario::load_scenario_file(f.string()));
        item.update(s);
        item["agents"] = s["agents"].size();
      } catch (const scenario::ScenarioError& e) {
        item["error"] = e.what();
      }
      list.push_back(std::move(item));
    }
    return json_response(200, {{"dir", dir.string()}, {"scenarios", std::move(list)}});
  });

  router.add("GET", "/api/scenarios/{name}", [dir](const HttpRequest& req) {
    const std::string& name = req.params.at("name");
    const fs::path file = dir / (name + ".json");
    std::error_code ec;
    if (!valid_name(name) || !fs::is_regular_file(file, ec))
      return json_error(404, "no scenario '" + name + "' in " + dir.string());
    const json j = json::parse(read_all(file), nullptr, false);
    if (j.is_discarded()) return json_error(500, "scenario '" + name + "' is not valid JSON");
    return json_response(200, j);
  });

  router.add_async("POST", "/api/scenarios/check", [workers](HttpRequest req, HttpReply reply) {
    if (req.body.empty()) return reply(json_error(400, "the request body must be a scenario (JSON)"));
    reply_from_pool(workers, std::move(reply), [body = std::move(req.body)] {
      // The check itself succeeds either way (200): a page validating as the user types
      // gets its answer without a failed request in the browser's console.
      try {
        json out = summary(scenario::parse_scenario_text(body, "scenario"));
        out["ok"] = true;
        return json_response(200, out);
      } catch (const scenario::ScenarioError& e) {
        return json_response(200, {{"ok", false}, {"error", e.what()}, {"path", e.path()}, {"detail", e.detail()}});
      }
    });
  });

  router.add_async("POST", "/api/scenarios/reference", [workers](HttpRequest req, HttpReply reply) {
    HttpResponse error;
    const auto points = reference_points(req, error);
    if (!points) return reply(std::move(error));
    if (req.body.empty()) return reply(json_error(400, "the request body must be a scenario (JSON)"));
    reply_from_pool(workers, std::move(reply), [body = std::move(req.body), n = *points] {
      try {
        return json_response(200,
                             reference_path(scenario::parse_scenario_text(body, "scenario"), n));
      } catch (const scenario::ScenarioError& e) {
        return scenario_error(e);
      }
    });
  });
}

}  // namespace testbed::server
