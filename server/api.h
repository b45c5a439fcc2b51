// The JSON API routes of testbed-server (docs/api.md), on top of the Hub.
#pragma once

#include "server/http_server.h"
#include "server/hub.h"

namespace testbed::server {

// Adds the live routes (robots, create/start/stop, estop) to `router`; the store's
// routes are in store_api.h. The hub must outlive the router.
void add_api_routes(Router& router, Hub& hub);

}  // namespace testbed::server
