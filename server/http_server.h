// HTTP/1.1 server for the JSON API (Boost.Beast), one session per connection, on the
// server's single io_context. Handlers run on that thread and must not block.
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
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
};

HttpResponse json_response(int status, const nlohmann::json& body);
// {"error": message} with the given status.
HttpResponse json_error(int status, const std::string& message);

using Handler = std::function<HttpResponse(const HttpRequest&)>;

// Routes by method and path pattern; segments in braces capture: "/api/experiments/{id}".
class Router {
 public:
  void add(const std::string& method, const std::string& pattern, Handler handler);
  // 404 {"error": "no route ..."} for an unknown path, 405 with an Allow header for a
  // known path and another method; a handler's exception becomes 500 with its message.
  HttpResponse dispatch(HttpRequest& request) const;

 private:
  struct Route {
    std::string method;
    std::vector<std::string> segments;
    Handler handler;
  };
  std::vector<Route> routes_;
};

struct HttpLimits {
  std::size_t max_body = 1 << 20;       // request bodies above are refused with 413
  std::size_t max_header = 16 << 10;    // request headers above are refused with 431
  std::size_t max_connections = 256;    // further connections are closed at once
  int idle_timeout_s = 60;              // an idle keep-alive connection is closed
};

class HttpServer {
 public:
  // Binds and listens at once (throws boost::system::system_error on failure, e.g.
  // the port in use); start() begins accepting. Port 0 picks a free port.
  HttpServer(boost::asio::io_context& io, const boost::asio::ip::tcp::endpoint& endpoint,
             const Router& router, HttpLimits limits = {});
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;
  // start(), stop() and open_sessions() run on the io_context's thread (or while it is
  // not running); port() from anywhere. Routes added to the router later are not seen.
  void start();
  void stop();  // closes the acceptor and every open session
  std::uint16_t port() const;
  std::size_t open_sessions() const;

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace testbed::server
