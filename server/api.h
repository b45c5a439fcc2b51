// The JSON API routes of testbed-server (docs/api.md), on top of the Hub.
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/thread_pool.hpp>

#include "server/http_server.h"
#include "server/hub.h"

namespace testbed::server {

// Adds the live routes (robots, create/start/stop, estop) to `router`; the store's
// routes are in store_api.h. The hub must outlive the router. With `workers`, a created
// experiment's scenario is parsed there (a body can be 1 MiB) and handed to the hub on
// `io`, the hub's thread; without, everything runs on the calling thread.
// The HTTP status of a core's outcome (docs/api.md): the one place they are decided.
int http_status(CommandStatus s);

void add_api_routes(Router& router, Hub& hub, boost::asio::io_context* io = nullptr,
                    boost::asio::thread_pool* workers = nullptr);

}  // namespace testbed::server
