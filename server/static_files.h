// The dashboard's files (web/) and its one library (uPlot, installed by npm into
// web/node_modules by ./testbed build). Flat folders only: GET / is index.html,
// GET /{file} a file of the web folder, GET /vendor/{file} a file of uPlot's dist/.
// Files are read when asked for (they are small), so an edited page needs only a reload.
#pragma once

#include <filesystem>
#include <string>

#include "server/http_server.h"

namespace testbed::server {

struct StaticFiles {
  std::filesystem::path web;     // index.html, *.js, *.css
  std::filesystem::path vendor;  // uPlot.iife.min.js, uPlot.min.css
};

// What is missing for the dashboard to work ("" when nothing), for a line at start-up.
std::string check_static_files(const StaticFiles& files);

// The Content-Type for a file name ("application/octet-stream" when unknown).
std::string content_type_for(const std::string& file_name);

void add_static_routes(Router& router, StaticFiles files);

}  // namespace testbed::server
