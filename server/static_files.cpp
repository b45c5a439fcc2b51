#include "server/static_files.h"

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>

namespace testbed::server {
namespace {

namespace fs = std::filesystem;

constexpr std::uintmax_t kMaxFile = 16 << 20;  // nothing of the dashboard is near this

bool valid_file_name(const std::string& name) {
  if (name.empty() || name.size() > 128 || name.front() == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-' || c == '.';
  });
}

HttpResponse serve(const fs::path& dir, const std::string& name, const std::string& missing_hint) {
  const fs::path file = dir / name;
  std::error_code ec;
  if (!valid_file_name(name) || !fs::is_regular_file(file, ec))
    return json_error(404, "no file '" + name + "'" + missing_hint);
  if (fs::file_size(file, ec) > kMaxFile) return json_error(500, "'" + name + "' is too large to serve");
  std::ifstream in(file, std::ios::binary);
  std::ostringstream body;
  body << in.rdbuf();
  if (!in.good() && !in.eof()) return json_error(500, "cannot read '" + name + "'");
  HttpResponse r;
  r.content_type = content_type_for(name);
  r.body = std::move(body).str();
  // Always revalidated: a lab edits the page and reloads.
  r.headers = {{"Cache-Control", "no-cache"}, {"X-Content-Type-Options", "nosniff"}};
  return r;
}

}  // namespace

std::string content_type_for(const std::string& name) {
  static const std::map<std::string, std::string> types = {
      {".html", "text/html; charset=utf-8"},  {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"}, {".css", "text/css; charset=utf-8"},
      {".json", "application/json"},          {".svg", "image/svg+xml"},
      {".png", "image/png"},                  {".ico", "image/x-icon"},
      {".txt", "text/plain; charset=utf-8"},  {".map", "application/json"}};
  const auto dot = name.rfind('.');
  if (dot == std::string::npos) return "application/octet-stream";
  const auto it = types.find(name.substr(dot));
  return it == types.end() ? "application/octet-stream" : it->second;
}

std::string check_static_files(const StaticFiles& f) {
  std::error_code ec;
  if (!fs::is_regular_file(f.web / "index.html", ec))
    return "no dashboard: " + (f.web / "index.html").string() + " is missing (--web DIR)";
  if (!fs::is_regular_file(f.vendor / "uPlot.iife.min.js", ec))
    return "the dashboard's plots need uPlot: " + f.vendor.string() +
           " is missing (./testbed build installs it with npm)";
  return "";
}

void add_static_routes(Router& router, StaticFiles files) {
  router.add("GET", "/", [files](const HttpRequest&) {
    return serve(files.web, "index.html", " (no dashboard in " + files.web.string() + ")");
  });
  router.add("GET", "/{file}", [files](const HttpRequest& req) {
    return serve(files.web, req.params.at("file"), "");
  });
  router.add("GET", "/vendor/{file}", [files](const HttpRequest& req) {
    return serve(files.vendor, req.params.at("file"), " (./testbed build installs the front-end libraries)");
  });
}

}  // namespace testbed::server
