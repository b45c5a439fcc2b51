// The JSON API routes of testbed-server (docs/api.md), on top of the Hub.
#pragma once

#include "server/http_server.h"
#include "server/hub.h"

namespace testbed::server {

// Adds every /api route to `router`. The hub must outlive the router.
void add_api_routes(Router& router, Hub& hub);

}  // namespace testbed::server
