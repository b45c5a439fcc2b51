// HTTP/1.1 server for the JSON API (Boost.Beast), one session per connection, on the
// server's single io_context. Handlers run on that thread and must not block: slow work
// goes to an async handler (reply later, from any thread) or a streamed body generator
// (run on the server's worker pool).
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <boost/beast/http/message.hpp>
#include <boost/beast/http/string_body.hpp>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace testbed::server {

struct HttpRequest {
  std::string method;                             // "GET", "POST", ...
  std::string target;                             // as received: "/api/x?a=1"
  std::string path;                               // percent-decoded path: "/api/x"
  std::map<std::string, std::string> query;       // decoded query parameters
  std::map<std::string, std::string> params;      // from the route pattern: {"id": "3"}
  std::map<std::string, std::string> headers;     // lower-case names
  std::string body;
  std::string remote;                             // peer address "127.0.0.1:5555"
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  // extra headers

  // Streamed body. When set, `body` is ignored and the body is sent as it is generated:
  // with Transfer-Encoding: chunked to HTTP/1.1 clients, delimited by closing the
  // connection for HTTP/1.0 ones. The session calls stream(chunk) with `chunk` empty,
  // the call appends the next piece (~64 KiB is a good size) and returns true if there
  // may be more, false if this was the last call; the piece from the last call is still
  // sent. Empty pieces are skipped, so `return true` with nothing appended is allowed.
  // Calls are sequential, never concurrent; the next one is made only after the previous
  // piece was written to the socket (one piece in memory). They run on the server's
  // worker pool if it has one, else on the io thread. If the first call throws, the
  // client gets 500 {"error": ...}; a later throw closes the connection after what was
  // sent (an HTTP/1.1 client sees a body without its last chunk; an HTTP/1.0 one cannot
  // tell). On any end (done, throw, client gone, stop()) the session destroys the
  // generator after its last call returned, on the pool if any. Status must allow a body
  // (not 1xx, 204, 304); headers must not set Content-Length or Transfer-Encoding (else
  // 500). The idle timeout bounds each write, not a generator call.
  std::function<bool(std::string& chunk)> stream;
};

HttpResponse json_response(int status, const nlohmann::json& body);
// {"error": message} with the given status.
HttpResponse json_error(int status, const std::string& message);

using Handler = std::function<HttpResponse(const HttpRequest&)>;

// Delivers an async handler's response (whole or streamed). Callable from any thread, at
// any time while the io_context exists (it posts to it); only the first call counts, later
// ones are ignored. After the connection has gone, or after the reply timeout (see
// HttpLimits::idle_timeout_s), it does nothing. Keeping it does not keep the connection.
using HttpReply = std::function<void(HttpResponse)>;
// Runs on the io thread and must return quickly; it may call `reply` before returning or
// keep it (copies share the once-only guard) and call it later, e.g. from a worker.
using AsyncHandler = std::function<void(HttpRequest request, HttpReply reply)>;

// A WebSocket upgrade request (beast::websocket::is_upgrade) for a path registered with
// Router::upgrade; runs on the io thread instead of routing. It either takes the
// connection — moves `stream` (and `request`) into its own session, which answers the
// handshake — and returns nullopt, or touches neither and returns the response to send
// instead (e.g. 503); the HTTP session then sends it and closes. An exception counts as a
// 500 answer, so it must not throw after taking the stream.
using UpgradeHandler = std::function<std::optional<HttpResponse>(
    boost::beast::tcp_stream& stream,
    boost::beast::http::request<boost::beast::http::string_body>& request)>;

// Runs after a request matched a route and before its handler, with the route's pattern
// ("/api/experiments/{id}"): a response answers the request instead (e.g. 401) and the
// handler is not called; nullopt lets the request through. Must not throw or block.
using RouteGuard =
    std::function<std::optional<HttpResponse>(const HttpRequest& request, const std::string& pattern)>;

// Routes by method and path pattern; segments in braces capture: "/api/experiments/{id}".
class Router {
 public:
  struct RouteInfo {
    std::string method;
    std::string pattern;
  };
  void add(const std::string& method, const std::string& pattern, Handler handler);
  void add_async(const std::string& method, const std::string& pattern, AsyncHandler handler);
  // 404 {"error": "no route ..."} for an unknown path, 405 with an Allow header for a
  // known path and another method; a handler's exception becomes 500 with its message.
  // An async route cannot answer here: 500 naming dispatch_async.
  HttpResponse dispatch(HttpRequest& request) const;
  // As dispatch, for every route; `reply` is called exactly once (synchronously unless an
  // async handler defers it). An exception thrown by an async handler before it replied
  // becomes 500; after it replied, it is ignored.
  void dispatch_async(HttpRequest request, HttpReply reply) const;

  // Every request that matches a route passes `guard` first (one guard; a second call
  // replaces it). Routing errors (400, 404, 405) are answered before it.
  void guard(RouteGuard guard) { guard_ = std::move(guard); }
  // The routes added so far, in order.
  std::vector<RouteInfo> routes() const;

  // WebSocket upgrades to exactly `path` (the target before any '?') go to `handler`;
  // other requests to it are routed as usual. A second call for a path replaces the first.
  void upgrade(const std::string& path, UpgradeHandler handler) {
    if (!path.starts_with('/') || !handler)
      throw std::invalid_argument("Router::upgrade: '" + path +
                                  "' needs a handler and a path starting with '/'");
    upgrades_[path] = std::move(handler);
  }
  // The upgrade handler for a request target, or nullptr.
  const UpgradeHandler* upgrade_for(std::string_view target) const {
    const auto it = upgrades_.find(std::string(target.substr(0, target.find('?'))));
    return it == upgrades_.end() ? nullptr : &it->second;
  }

 private:
  struct Route {
    std::string method;
    std::string pattern;
    std::vector<std::string> segments;
    Handler handler;  // exactly one of the two is set
    AsyncHandler async_handler;
  };
  void add_route(const std::string& method, const std::string& pattern, Route route);
  // The route for the request (filling its path, query and params), or nullptr with the
  // 400, 404 or 405 answer, or the guard's refusal, in `error`.
  const Route* find(HttpRequest& request, HttpResponse& error) const;
  std::vector<Route> routes_;
  RouteGuard guard_;
  std::map<std::string, UpgradeHandler> upgrades_;
};

// Who gets a connection is decided by server/http_admission.h (which explains the
// policy); these are its limits.
struct HttpLimits {
  std::size_t max_body = 1 << 20;       // request bodies above are refused with 413
  std::size_t max_header = 16 << 10;    // request headers above are refused with 431
  std::size_t max_connections = 256;    // open at once, the reserve included (> reserve):
                                        // past the ordinary slots the oldest connection
                                        // that is not busy is evicted for a new one
  std::size_t max_per_peer = 64;        // open at once from one IP address: past it the
                                        // peer's own oldest idle or reading one is evicted
  std::size_t reserve = 16;             // slots for when every other connection is busy:
                                        // such a connection serves only `reserved_for`
                                        // requests (others get 503), then closes
  std::vector<std::string> reserved_for = {"POST /api/estop"};  // "METHOD /path"
  int header_timeout_s = 5;             // a request's header must be whole within this of
                                        // the accept or of the request's first byte, else
                                        // the connection is closed unanswered
  int idle_timeout_s = 60;              // an idle keep-alive connection is closed, a
                                        // stalled write or body aborted, and an async
                                        // handler that has not replied by then answered 500
};

// What the server did with connections so far (HttpServer::counters()).
struct HttpCounters {
  std::uint64_t accepted = 0;  // taken, the reserved ones included
  std::uint64_t reserved = 0;  // taken into the reserve
  std::uint64_t evicted = 0;   // closed to make room for a newer one
  std::uint64_t refused = 0;   // answered 503 at once, unread
};

class HttpServer {
 public:
  // Binds and listens at once (throws boost::system::system_error on failure, e.g.
  // the port in use); start() begins accepting. Port 0 picks a free port.
  // `workers` (optional, not owned) runs streamed-body generators; without it they run on
  // the io thread. A generator call counts as work of `io` (run() does not return before
  // its result is handled) and posts back to it: join the pool after io.run() returned,
  // before `io` is destroyed.
  HttpServer(boost::asio::io_context& io, const boost::asio::ip::tcp::endpoint& endpoint,
             const Router& router, HttpLimits limits = {},
             boost::asio::thread_pool* workers = nullptr);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;
  // start(), stop() and open_sessions() run on the io_context's thread (or while it is
  // not running); port() from anywhere. Routes added to the router later are not seen.
  void start();
  void stop();  // closes the acceptor and every open session
  std::uint16_t port() const;
  std::size_t open_sessions() const;
  HttpCounters counters() const;

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace testbed::server
