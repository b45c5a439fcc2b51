// Who may do what over HTTP and the WebSocket (docs/api.md, "Authorization"). Reading is
// open to loopback peers; a change (any method but GET and HEAD) needs the bearer token,
// except E-STOP, which anyone who reaches the server may send, and the two previews that
// change nothing (POST /api/scenarios/check, /api/scenarios/reference). A peer that is not
// on loopback needs the token for everything but E-STOP. A WebSocket upgrade must come
// without Origin or from an allowed one. Applied by the Router's guard (route_guard) and
// around the /ws upgrade handler (guard_upgrade), nowhere else.
#pragma once

#include <boost/asio/ip/tcp.hpp>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "server/http_server.h"

namespace testbed::server {

struct AccessConfig {
  std::string token;                         // the bearer token (>= kMinTokenLength chars)
  std::string token_file;                    // where it is, told to loopback peers on a 401
  std::vector<std::string> allowed_origins;  // extra WebSocket origins, "http://host:port"
};

class AccessPolicy {
 public:
  // Throws std::invalid_argument for a token shorter than kMinTokenLength or an allowed
  // origin that is not "http://..." or "https://...".
  explicit AccessPolicy(AccessConfig config);

  // For a request that matched `pattern`: 401 {"error"} with WWW-Authenticate: Bearer when
  // it needs the token and has none or a wrong one; nullopt to let it through.
  std::optional<HttpResponse> check(const HttpRequest& request, const std::string& pattern) const;
  // For a WebSocket upgrade arriving at the server's `local` endpoint: 403 {"error"} for an
  // Origin that is not allowed, then as check() for a read (the token may also be the
  // `token` query parameter, since browsers cannot set headers on a WebSocket).
  std::optional<HttpResponse> check_upgrade(const HttpRequest& request,
                                            const boost::asio::ip::tcp::endpoint& local) const;
  // An Origin naming this server as reached (`local`) or 127.0.0.1, localhost or [::1] at
  // its port, or one of allowed_origins; compared without case.
  bool origin_allowed(std::string_view origin, const boost::asio::ip::tcp::endpoint& local) const;

  // E-STOP: open to every peer.
  static bool always_open(const std::string& method, const std::string& pattern);
  // Changes nothing: open to loopback peers (GET, HEAD and the two previews).
  static bool is_read(const std::string& method, const std::string& pattern);

 private:
  enum class Token { absent, wrong, right };
  Token token_in(const HttpRequest& request, bool query_allowed) const;
  HttpResponse unauthorized(const HttpRequest& request, Token token) const;

  AccessConfig config_;
};

// Whether `remote` ("127.0.0.1:5555", "[::1]:80", as HttpRequest::remote) is a loopback
// address (IPv4-mapped ones included). Unparsable or empty: false.
bool is_loopback_peer(std::string_view remote);

// The Router guard applying `policy` (Router::guard).
RouteGuard route_guard(std::shared_ptr<const AccessPolicy> policy);
// `inner` behind policy->check_upgrade (Router::upgrade("/ws", ...)).
UpgradeHandler guard_upgrade(std::shared_ptr<const AccessPolicy> policy, UpgradeHandler inner);

}  // namespace testbed::server
