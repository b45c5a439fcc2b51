// HTTP/1.1 server: target decoding, Router, the accept loop (sessions: http_session.cpp).
#include "server/http_server.h"

#include <algorithm>
#include <atomic>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core/bind_handler.hpp>
#include <chrono>
#include <iostream>
#include <optional>
#include <set>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "server/bind_error.h"
#include "server/http_session.h"

namespace testbed::server {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
using tcp = asio::ip::tcp;
using beast::error_code;
using detail::HttpSession;
using detail::SessionContext;

constexpr std::chrono::milliseconds kAcceptRetry{100};  // pause after e.g. EMFILE

// ---- target decoding ----------------------------------------------------------------

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// Nullopt on a malformed escape ("%", "%4", "%zz"). '+' is a space only in query strings.
std::optional<std::string> percent_decode(std::string_view s, bool plus_is_space) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%') {
      if (i + 2 >= s.size()) return std::nullopt;
      const int hi = hex_value(s[i + 1]);
      const int lo = hex_value(s[i + 2]);
      if (hi < 0 || lo < 0) return std::nullopt;
      out += static_cast<char>(hi * 16 + lo);
      i += 2;
    } else {
      out += (plus_is_space && s[i] == '+') ? ' ' : s[i];
    }
  }
  return out;
}

std::vector<std::string_view> split(std::string_view s, char separator) {
  std::vector<std::string_view> parts;
  for (std::size_t start = 0;;) {
    const std::size_t end = s.find(separator, start);
    parts.push_back(s.substr(start, end == std::string_view::npos ? end : end - start));
    if (end == std::string_view::npos) return parts;
    start = end + 1;
  }
}

// Fills request.path, request.query and the decoded path segments from request.target.
bool decode_target(HttpRequest& request, std::vector<std::string>& segments) {
  const std::string_view target = request.target;
  const std::size_t question = target.find('?');
  const std::string_view raw_path = target.substr(0, question);
  auto path = percent_decode(raw_path, false);
  if (!path) return false;
  for (std::string_view raw : split(raw_path, '/')) {
    auto segment = percent_decode(raw, false);
    if (!segment) return false;
    segments.push_back(std::move(*segment));
  }
  request.path = std::move(*path);
  request.query.clear();
  if (question == std::string_view::npos) return true;
  for (std::string_view pair : split(target.substr(question + 1), '&')) {
    if (pair.empty()) continue;
    const std::size_t equals = pair.find('=');
    auto key = percent_decode(pair.substr(0, equals), true);
    auto value = percent_decode(
        equals == std::string_view::npos ? std::string_view{} : pair.substr(equals + 1), true);
    if (!key || !value) return false;
    request.query.insert_or_assign(std::move(*key), std::move(*value));
  }
  return true;
}

// "{name}": braces around a non-empty name without braces.
bool is_capture(const std::string& segment) {
  return segment.size() > 2 && segment.front() == '{' &&
         segment.find_first_of("{}", 1) == segment.size() - 1;
}

bool match(const std::vector<std::string>& pattern, const std::vector<std::string>& path,
           std::map<std::string, std::string>& params) {
  if (pattern.size() != path.size()) return false;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (!is_capture(pattern[i])) {
      if (pattern[i] != path[i]) return false;
    } else if (path[i].empty()) {
      return false;
    } else {
      params[pattern[i].substr(1, pattern[i].size() - 2)] = path[i];
    }
  }
  return true;
}

// Only the first call reaches `reply`; copies share the guard.
HttpReply reply_once(HttpReply reply) {
  auto done = std::make_shared<std::atomic<bool>>(false);
  return [done, reply = std::move(reply)](HttpResponse response) {
    if (!done->exchange(true)) reply(std::move(response));
  };
}

HttpResponse call(const Handler& handler, const HttpRequest& request) {
  try {
    return handler(request);
  } catch (const std::exception& e) {
    return json_error(500, e.what());
  } catch (...) {
    return json_error(500, "handler threw a non-standard exception");
  }
}

}  // namespace

// ---- JSON responses and the router --------------------------------------------------

HttpResponse json_response(int status, const nlohmann::json& body) {
  HttpResponse response;
  response.status = status;
  // Invalid UTF-8 (e.g. from a decoded path) is replaced rather than thrown.
  response.body = body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return response;
}

HttpResponse json_error(int status, const std::string& message) {
  return json_response(status, {{"error", message}});
}

void Router::add(const std::string& method, const std::string& pattern, Handler handler) {
  Route route;
  route.handler = std::move(handler);
  add_route(method, pattern, std::move(route));
}

void Router::add_async(const std::string& method, const std::string& pattern,
                       AsyncHandler handler) {
  Route route;
  route.async_handler = std::move(handler);
  add_route(method, pattern, std::move(route));
}

void Router::add_route(const std::string& method, const std::string& pattern, Route route) {
  if (method.empty() || !(route.handler || route.async_handler) || !pattern.starts_with('/'))
    throw std::invalid_argument("Router::add: '" + method + " " + pattern +
                                "' needs a method, a handler and a pattern starting with '/'");
  for (std::string_view s : split(pattern, '/')) {
    const std::string segment(s);
    if (segment.find_first_of("{}") != std::string::npos && !is_capture(segment))
      throw std::invalid_argument("Router::add: pattern '" + pattern + "': bad segment '" +
                                  segment + "', expected {name}");
    route.segments.push_back(segment);
  }
  route.method = method;
  route.pattern = pattern;
  routes_.push_back(std::move(route));
}

std::vector<Router::RouteInfo> Router::routes() const {
  std::vector<RouteInfo> out;
  for (const Route& route : routes_) out.push_back({route.method, route.pattern});
  return out;
}

const Router::Route* Router::find(HttpRequest& request, HttpResponse& error) const {
  std::vector<std::string> segments;
  if (request.target.empty()) {  // built in code rather than received: use path as given
    for (std::string_view s : split(request.path, '/')) segments.emplace_back(s);
  } else if (!decode_target(request, segments)) {
    error = json_error(400, "malformed percent escape in '" + request.target + "'");
    return nullptr;
  }
  // The match with the fewest captures wins ("/x/current" over "/x/{id}"), then the first.
  const Route* best = nullptr;
  std::map<std::string, std::string> best_params;
  std::set<std::string> allowed;
  for (const Route& route : routes_) {
    std::map<std::string, std::string> params;
    if (!match(route.segments, segments, params)) continue;
    allowed.insert(route.method);
    if (route.method != request.method) continue;
    if (best == nullptr || params.size() < best_params.size()) {
      best = &route;
      best_params = std::move(params);
    }
  }
  if (allowed.empty()) {
    error = json_error(404, "no route for " + request.method + " " + request.path);
  } else if (best == nullptr) {
    error = json_error(405, "method " + request.method + " not allowed for " + request.path);
    std::string allow;
    for (const std::string& m : allowed) allow += (allow.empty() ? "" : ", ") + m;
    error.headers.emplace_back("Allow", std::move(allow));
  } else {
    request.params = std::move(best_params);
    if (guard_) {
      if (auto refusal = guard_(request, best->pattern)) {
        error = std::move(*refusal);
        return nullptr;
      }
    }
  }
  return best;
}

HttpResponse Router::dispatch(HttpRequest& request) const {
  HttpResponse error;
  const Route* route = find(request, error);
  if (route == nullptr) return error;
  if (!route->handler)
    return json_error(500, "route " + request.method + " " + request.path +
                               " is asynchronous: use Router::dispatch_async");
  return call(route->handler, request);
}

void Router::dispatch_async(HttpRequest request, HttpReply reply) const {
  HttpResponse error;
  const Route* route = find(request, error);
  if (route == nullptr) return reply(std::move(error));
  if (route->handler) return reply(call(route->handler, request));
  HttpReply once = reply_once(std::move(reply));
  try {
    route->async_handler(std::move(request), once);
  } catch (const std::exception& e) {
    once(json_error(500, e.what()));
  } catch (...) {
    once(json_error(500, "handler threw a non-standard exception"));
  }
}

// ---- the listener -------------------------------------------------------------------

struct HttpServer::Impl : std::enable_shared_from_this<HttpServer::Impl> {
  Impl(asio::io_context& io, const tcp::endpoint& endpoint, std::shared_ptr<const SessionContext> c)
      : acceptor(io), retry(io), context(std::move(c)) {
    acceptor.open(endpoint.protocol());
    acceptor.set_option(asio::socket_base::reuse_address(true));
    error_code ec;
    if (acceptor.bind(endpoint, ec))  // e.g. another server on this port
      throw BindError("HTTP", "--http-port", endpoint.address().to_string(), endpoint.port(), ec);
    acceptor.listen(asio::socket_base::max_listen_connections);
    port = acceptor.local_endpoint().port();
  }

  void accept() {
    acceptor.async_accept(beast::bind_front_handler(&Impl::on_accept, shared_from_this()));
  }

  void on_accept(error_code ec, tcp::socket socket) {
    if (stopped || ec == asio::error::operation_aborted) return;
    if (ec) {  // e.g. out of file descriptors: retry later rather than spin
      std::cerr << "http accept: " << ec.message() << '\n';
      retry.expires_after(kAcceptRetry);
      retry.async_wait([self = shared_from_this()](error_code e) {
        if (!e && !self->stopped) self->accept();
      });
      return;
    }
    admit(std::move(socket));
    accept();
  }

  // The admission policy (http_admission.h) decides; this carries it out.
  void admit(tcp::socket socket) {
    std::vector<std::shared_ptr<HttpSession>> live;
    std::vector<ConnectionView> views;
    for (const auto& weak : sessions)
      if (auto s = weak.lock()) views.push_back(s->view()), live.push_back(std::move(s));
    error_code ec;
    const std::string peer = socket.remote_endpoint(ec).address().to_string();
    if (ec) return;  // already gone
    const Admission a = server::admit(context->admission, AdmissionClock::now(), peer, views);
    if (!a.accepted()) {
      ++counters.refused;
      return refuse(socket, a.reason);
    }
    if (a.evict) {
      for (const auto& s : live)
        if (s->view().id == *a.evict) s->close();
      ++counters.evicted;
    }
    ++counters.accepted;
    if (a.reserved) ++counters.reserved;
    sessions.clear();
    for (const auto& s : live)
      if (!a.evict || s->view().id != *a.evict) sessions.push_back(s);
    auto session = std::make_shared<HttpSession>(std::move(socket), context, ++next_id, a.reserved);
    sessions.push_back(session);
    session->run();
  }

  // 503 at once, without reading the request (a fresh socket's buffer takes it whole).
  static void refuse(tcp::socket& socket, const char* reason) {
    const std::string body =
        std::string(R"({"error":"too many connections ()") + reason + R"(): retry shortly"})";
    const std::string response =
        "HTTP/1.1 503 Service Unavailable\r\nServer: testbed-server\r\n"
        "Content-Type: application/json\r\nCache-Control: no-store\r\nRetry-After: 1\r\n"
        "Connection: close\r\nContent-Length: " +
        std::to_string(body.size()) + "\r\n\r\n" + body;
    error_code ec;
    socket.non_blocking(true, ec);
    socket.write_some(asio::buffer(response), ec);
    socket.shutdown(tcp::socket::shutdown_send, ec);
    socket.close(ec);
  }

  void stop() {
    stopped = true;
    error_code ec;
    acceptor.close(ec);
    retry.cancel();
    for (const auto& weak : sessions)
      if (auto session = weak.lock()) session->close();
  }

  tcp::acceptor acceptor;
  asio::steady_timer retry;
  std::shared_ptr<const SessionContext> context;
  std::vector<std::weak_ptr<HttpSession>> sessions;
  std::uint64_t next_id = 0;
  HttpCounters counters;
  std::uint16_t port = 0;
  bool started = false;
  bool stopped = false;
};

HttpServer::HttpServer(asio::io_context& io, const tcp::endpoint& endpoint, const Router& router,
                       HttpLimits limits, asio::thread_pool* workers) {
  if (limits.max_header == 0 || limits.max_connections == 0 || limits.idle_timeout_s <= 0 ||
      limits.header_timeout_s <= 0 || limits.max_per_peer == 0)
    throw std::invalid_argument(
        "HttpLimits: max_header, max_connections, max_per_peer, header_timeout_s and "
        "idle_timeout_s must be > 0");
  if (limits.reserve >= limits.max_connections)
    throw std::invalid_argument("HttpLimits: reserve must be below max_connections");
  AdmissionLimits admission;
  admission.max_connections = limits.max_connections;
  admission.max_per_peer = limits.max_per_peer;
  admission.reserve = limits.reserve;
  admission.header_timeout = std::chrono::seconds(limits.header_timeout_s);
  admission.idle_timeout = std::chrono::seconds(limits.idle_timeout_s);
  admission.linger =
      std::min<std::chrono::milliseconds>(std::chrono::seconds(2), admission.idle_timeout);
  auto context =
      std::make_shared<const SessionContext>(SessionContext{router, limits, workers, admission});
  impl_ = std::make_shared<Impl>(io, endpoint, std::move(context));
}

HttpServer::~HttpServer() { impl_->stop(); }

void HttpServer::start() {
  if (!std::exchange(impl_->started, true) && !impl_->stopped) impl_->accept();
}

void HttpServer::stop() { impl_->stop(); }

std::uint16_t HttpServer::port() const { return impl_->port; }

HttpCounters HttpServer::counters() const { return impl_->counters; }

std::size_t HttpServer::open_sessions() const {
  return static_cast<std::size_t>(
      std::count_if(impl_->sessions.begin(), impl_->sessions.end(),
                    [](const std::weak_ptr<HttpSession>& s) { return !s.expired(); }));
}

}  // namespace testbed::server
