// The routes that read the experiment store (history, samples, events, stats) and edit
// notes and tags. Store reads run on a worker pool with a read-only connection per
// worker thread, never on the io thread that also serves the robots' UDP traffic;
// edits go through the store's one writer thread.
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/thread_pool.hpp>
#include <string>

#include "db/writer.h"
#include "server/http_server.h"
#include "server/hub.h"

namespace testbed::server {

struct StoreApi {
  boost::asio::io_context& io;     // where the hub lives
  boost::asio::thread_pool& pool;  // where store reads run
  std::string db_path;
  db::Writer& writer;
  Hub& hub;
};

// Adds GET /api/store, GET /api/experiments (paged), GET /api/experiments/{id}, GET .../samples,
// GET .../events, GET .../stats and PATCH /api/experiments/{id}. `api` must outlive the router.
void add_store_routes(Router& router, StoreApi& api);

}  // namespace testbed::server
