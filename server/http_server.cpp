// HTTP/1.1 server: target decoding, Router, one Session per connection, the accept loop.
#include "server/http_server.h"

#include <algorithm>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <cctype>
#include <chrono>
#include <iostream>
#include <limits>
#include <optional>
#include <set>
#include <stdexcept>
#include <string_view>
#include <utility>

namespace testbed::server {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using beast::error_code;

constexpr std::chrono::seconds kLingerMax{2};           // drain time after a closing response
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

// ---- sessions -----------------------------------------------------------------------

// What the listener and its sessions share; fixed once the server is built.
struct Context {
  Router router;
  HttpLimits limits;
};

std::string str(beast::string_view s) { return std::string(s.data(), s.size()); }

std::string format_endpoint(const tcp::endpoint& endpoint) {
  const std::string address = endpoint.address().to_string();
  return (endpoint.address().is_v6() ? "[" + address + "]" : address) + ":" +
         std::to_string(endpoint.port());
}

HttpRequest make_request(http::request<http::string_body>& message, const std::string& remote) {
  HttpRequest request;
  request.method = str(message.method_string());
  request.target = str(message.target());
  for (const auto& field : message) {
    std::string name = str(field.name_string());
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    auto [it, inserted] = request.headers.try_emplace(std::move(name), str(field.value()));
    if (!inserted) it->second += ", " + str(field.value());  // repeated fields combine
  }
  request.body = std::move(message.body());
  request.remote = remote;
  return request;
}

bool has_line_break(std::string_view s) { return s.find_first_of("\r\n") != s.npos; }

// Throws std::invalid_argument for a status or extra header Beast cannot send.
http::response<http::string_body> to_beast(HttpResponse in, unsigned version, bool keep_alive) {
  if (in.status < 100 || in.status > 599)
    throw std::invalid_argument("handler returned HTTP status " + std::to_string(in.status));
  http::response<http::string_body> out{static_cast<http::status>(in.status), version};
  out.set(http::field::server, "testbed-server");
  out.set(http::field::content_type, in.content_type);
  if (in.content_type.starts_with("application/json"))
    out.set(http::field::cache_control, "no-store");
  for (const auto& [name, value] : in.headers) {
    if (name.empty() || has_line_break(name) || has_line_break(value))
      throw std::invalid_argument("handler returned a malformed header '" + name + "'");
    out.erase(name);  // an extra header replaces a default of the same name
  }
  for (const auto& [name, value] : in.headers) out.insert(name, value);
  out.keep_alive(keep_alive);
  out.body() = std::move(in.body);
  out.prepare_payload();
  return out;
}

class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket socket, std::shared_ptr<const Context> context)
      : stream_(std::move(socket)), context_(std::move(context)) {
    error_code ec;
    remote_ = format_endpoint(stream_.socket().remote_endpoint(ec));
  }
  void run() { do_read(); }
  void close() { stream_.close(); }  // pending operations end with operation_aborted

 private:
  void do_read() {
    const HttpLimits& limits = context_->limits;
    parser_.emplace();
    parser_->body_limit(limits.max_body);
    parser_->header_limit(static_cast<std::uint32_t>(
        std::min<std::size_t>(limits.max_header, std::numeric_limits<std::uint32_t>::max())));
    stream_.expires_after(std::chrono::seconds(limits.idle_timeout_s));
    http::async_read(stream_, buffer_, *parser_,
                     beast::bind_front_handler(&Session::on_read, shared_from_this()));
  }

  void on_read(error_code ec, std::size_t) {
    const HttpLimits& limits = context_->limits;
    if (ec == http::error::end_of_stream) return linger();  // the client is done
    if (ec == http::error::body_limit)
      return refuse(413, "request body exceeds " + std::to_string(limits.max_body) + " bytes");
    if (ec == http::error::header_limit)
      return refuse(431, "request header exceeds " + std::to_string(limits.max_header) + " bytes");
    if (ec && ec.category() == make_error_code(http::error::bad_method).category())
      return refuse(400, "malformed HTTP request: " + ec.message());
    if (ec) return fail(ec, "read");

    auto& message = parser_->get();
    HttpResponse response;
    try {
      HttpRequest request = make_request(message, remote_);
      response = context_->router.dispatch(request);
    } catch (const std::exception& e) {
      response = json_error(500, e.what());
    }
    respond(std::move(response), message.version(), message.keep_alive());
  }

  // The request could not be read: answer, then close.
  void refuse(int status, const std::string& message) {
    respond(json_error(status, message), 11, false);
  }

  void respond(HttpResponse response, unsigned version, bool keep_alive) {
    try {
      try {
        response_ = to_beast(std::move(response), version, keep_alive);
      } catch (const std::exception& e) {
        response_ = to_beast(json_error(500, e.what()), version, keep_alive);
      }
    } catch (const std::exception& e) {  // nothing left to send
      std::cerr << "http session " << remote_ << ": " << e.what() << '\n';
      return stream_.close();
    }
    stream_.expires_after(std::chrono::seconds(context_->limits.idle_timeout_s));
    http::async_write(stream_, response_,
                      beast::bind_front_handler(&Session::on_write, shared_from_this()));
  }

  void on_write(error_code ec, std::size_t) {
    if (ec) return fail(ec, "write");
    if (response_.need_eof()) return linger();
    do_read();
  }

  // After a closing response: half-close, then read and discard what the client still sends
  // until it closes (or kLingerMax), so unread input does not reset the connection before
  // the client has read the response.
  void linger() {
    error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.expires_after(
        std::min(kLingerMax, std::chrono::seconds(context_->limits.idle_timeout_s)));
    drain();
  }

  void drain() {
    stream_.async_read_some(buffer_.prepare(4096),
                            beast::bind_front_handler(&Session::on_drain, shared_from_this()));
  }

  void on_drain(error_code ec, std::size_t) {
    if (ec) return stream_.close();  // end of stream, timeout or reset: done either way
    drain();
  }

  // Disconnects, timeouts and stop() are the normal ways a session ends; others are logged.
  void fail(error_code ec, const char* what) {
    if (ec == asio::error::operation_aborted || ec == beast::error::timeout ||
        ec == asio::error::eof || ec == asio::error::connection_reset ||
        ec == asio::error::broken_pipe || ec == asio::error::bad_descriptor)
      return;
    std::cerr << "http session " << remote_ << ": " << what << ": " << ec.message() << '\n';
  }

  beast::tcp_stream stream_;
  std::shared_ptr<const Context> context_;
  std::string remote_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  http::response<http::string_body> response_;  // kept alive until the write completes
};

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
  if (method.empty() || !handler || !pattern.starts_with('/'))
    throw std::invalid_argument("Router::add: '" + method + " " + pattern +
                                "' needs a method, a handler and a pattern starting with '/'");
  std::vector<std::string> segments;
  for (std::string_view s : split(pattern, '/')) {
    const std::string segment(s);
    if (segment.find_first_of("{}") != std::string::npos && !is_capture(segment))
      throw std::invalid_argument("Router::add: pattern '" + pattern + "': bad segment '" +
                                  segment + "', expected {name}");
    segments.push_back(segment);
  }
  routes_.push_back({method, std::move(segments), std::move(handler)});
}

HttpResponse Router::dispatch(HttpRequest& request) const {
  std::vector<std::string> segments;
  if (request.target.empty()) {  // built in code rather than received: use path as given
    for (std::string_view s : split(request.path, '/')) segments.emplace_back(s);
  } else if (!decode_target(request, segments)) {
    return json_error(400, "malformed percent escape in '" + request.target + "'");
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
  if (allowed.empty())
    return json_error(404, "no route for " + request.method + " " + request.path);
  if (best == nullptr) {
    HttpResponse response =
        json_error(405, "method " + request.method + " not allowed for " + request.path);
    std::string allow;
    for (const std::string& m : allowed) allow += (allow.empty() ? "" : ", ") + m;
    response.headers.emplace_back("Allow", std::move(allow));
    return response;
  }
  request.params = std::move(best_params);
  try {
    return best->handler(request);
  } catch (const std::exception& e) {
    return json_error(500, e.what());
  } catch (...) {
    return json_error(500, "handler threw a non-standard exception");
  }
}

// ---- the listener -------------------------------------------------------------------

struct HttpServer::Impl : std::enable_shared_from_this<HttpServer::Impl> {
  Impl(asio::io_context& io, const tcp::endpoint& endpoint, std::shared_ptr<const Context> c)
      : acceptor(io), retry(io), context(std::move(c)) {
    acceptor.open(endpoint.protocol());
    acceptor.set_option(asio::socket_base::reuse_address(true));
    acceptor.bind(endpoint);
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
    std::erase_if(sessions, [](const std::weak_ptr<Session>& s) { return s.expired(); });
    if (sessions.size() >= context->limits.max_connections) {
      socket.close(ec);  // over the cap
    } else {
      auto session = std::make_shared<Session>(std::move(socket), context);
      sessions.push_back(session);
      session->run();
    }
    accept();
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
  std::shared_ptr<const Context> context;
  std::vector<std::weak_ptr<Session>> sessions;
  std::uint16_t port = 0;
  bool started = false;
  bool stopped = false;
};

HttpServer::HttpServer(asio::io_context& io, const tcp::endpoint& endpoint, const Router& router,
                       HttpLimits limits) {
  if (limits.max_header == 0 || limits.max_connections == 0 || limits.idle_timeout_s <= 0)
    throw std::invalid_argument(
        "HttpLimits: max_header, max_connections and idle_timeout_s must be > 0");
  impl_ = std::make_shared<Impl>(io, endpoint,
                                 std::make_shared<const Context>(Context{router, limits}));
}

HttpServer::~HttpServer() { impl_->stop(); }

void HttpServer::start() {
  if (!std::exchange(impl_->started, true) && !impl_->stopped) impl_->accept();
}

void HttpServer::stop() { impl_->stop(); }

std::uint16_t HttpServer::port() const { return impl_->port; }

std::size_t HttpServer::open_sessions() const {
  return static_cast<std::size_t>(
      std::count_if(impl_->sessions.begin(), impl_->sessions.end(),
                    [](const std::weak_ptr<Session>& s) { return !s.expired(); }));
}

}  // namespace testbed::server
