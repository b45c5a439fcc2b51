#include "server/access_policy.h"

#include <algorithm>
#include <array>
#include <boost/beast/core/string.hpp>
#include <boost/beast/http.hpp>
#include <cctype>
#include <stdexcept>
#include <utility>

#include "server/auth_token.h"

namespace testbed::server {
namespace {

namespace asio = boost::asio;
namespace http = boost::beast::http;
using tcp = asio::ip::tcp;

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

asio::ip::address unmapped(const asio::ip::address& a) {
  if (a.is_v6() && a.to_v6().is_v4_mapped())
    return asio::ip::make_address_v4(asio::ip::v4_mapped, a.to_v6());
  return a;
}

std::string host_port(const asio::ip::address& address, unsigned short port) {
  const asio::ip::address a = unmapped(address);
  const std::string text = a.to_string();
  return (a.is_v6() ? "[" + text + "]" : text) + ":" + std::to_string(port);
}

std::string without_trailing_slash(std::string s) {
  while (s.ends_with('/')) s.pop_back();
  return s;
}

// The value of `key` in the query of `target`, as sent (the token is plain hex).
std::optional<std::string> query_value(std::string_view target, std::string_view key) {
  const std::size_t question = target.find('?');
  if (question == std::string_view::npos) return std::nullopt;
  std::string_view query = target.substr(question + 1);
  while (!query.empty()) {
    const std::size_t amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    if (pair.starts_with(key) && pair.size() > key.size() && pair[key.size()] == '=')
      return std::string(pair.substr(key.size() + 1));
    if (amp == std::string_view::npos) break;
    query.remove_prefix(amp + 1);
  }
  return std::nullopt;
}

std::string str(boost::beast::string_view s) { return std::string(s.data(), s.size()); }

}  // namespace

AccessPolicy::AccessPolicy(AccessConfig config) : config_(std::move(config)) {
  if (config_.token.size() < kMinTokenLength)
    throw std::invalid_argument("AccessPolicy: the token needs at least " +
                                std::to_string(kMinTokenLength) + " characters");
  for (std::string& origin : config_.allowed_origins) {
    origin = without_trailing_slash(lower(origin));
    if (!(origin.starts_with("http://") || origin.starts_with("https://")) ||
        origin.find('/', origin.find("//") + 2) != std::string::npos)
      throw std::invalid_argument("--allow-origin '" + origin +
                                  "': expected http://HOST[:PORT] or https://HOST[:PORT]");
  }
}

bool AccessPolicy::always_open(const std::string& method, const std::string& pattern) {
  return method == "POST" && pattern == "/api/estop";
}

bool AccessPolicy::is_read(const std::string& method, const std::string& pattern) {
  if (method == "GET" || method == "HEAD") return true;
  return method == "POST" && (pattern == "/api/scenarios/check" || pattern == "/api/scenarios/reference");
}

AccessPolicy::Token AccessPolicy::token_in(const HttpRequest& request, bool query_allowed) const {
  std::optional<std::string> given;
  if (const auto it = request.headers.find("authorization"); it != request.headers.end()) {
    std::string_view value = it->second;
    constexpr std::string_view kScheme = "bearer ";
    if (value.size() <= kScheme.size() || lower(value.substr(0, kScheme.size())) != kScheme)
      return Token::wrong;
    value.remove_prefix(kScheme.size());
    while (value.starts_with(' ')) value.remove_prefix(1);
    while (value.ends_with(' ')) value.remove_suffix(1);
    given = std::string(value);
  } else if (query_allowed) {
    if (const auto it = request.query.find("token"); it != request.query.end()) given = it->second;
  }
  if (!given) return Token::absent;
  return tokens_equal(*given, config_.token) ? Token::right : Token::wrong;
}

HttpResponse AccessPolicy::unauthorized(const HttpRequest& request, Token token) const {
  const bool loopback = is_loopback_peer(request.remote);
  std::string message = token == Token::wrong
                            ? "wrong token: "
                            : (loopback ? "this request changes the testbed: "
                                        : "requests from other machines need the token: ");
  message += "send the server's token as 'Authorization: Bearer TOKEN'";
  nlohmann::json body = {{"error", message}};
  if (loopback && !config_.token_file.empty()) body["token_file"] = config_.token_file;
  HttpResponse response = json_response(401, body);
  response.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"testbed\"");
  return response;
}

std::optional<HttpResponse> AccessPolicy::check(const HttpRequest& request,
                                                const std::string& pattern) const {
  if (always_open(request.method, pattern)) return std::nullopt;
  // On loopback a read needs no token, so a stale one sent along does not matter.
  if (is_read(request.method, pattern) && is_loopback_peer(request.remote)) return std::nullopt;
  const Token token = token_in(request, false);
  if (token == Token::right) return std::nullopt;
  return unauthorized(request, token);
}

std::optional<HttpResponse> AccessPolicy::check_upgrade(const HttpRequest& request,
                                                        const tcp::endpoint& local) const {
  if (const auto it = request.headers.find("origin");
      it != request.headers.end() && !origin_allowed(it->second, local))
    return json_error(403, "WebSocket from origin '" + it->second +
                               "' refused: only the dashboard served by this server (or an "
                               "origin given with --allow-origin) may open the feed");
  if (is_loopback_peer(request.remote)) return std::nullopt;
  const Token token = token_in(request, true);
  if (token == Token::right) return std::nullopt;
  return unauthorized(request, token);
}

bool AccessPolicy::origin_allowed(std::string_view origin, const tcp::endpoint& local) const {
  const std::string o = without_trailing_slash(lower(origin));
  const std::string port = std::to_string(local.port());
  const std::array<std::string, 4> own = {"http://" + host_port(local.address(), local.port()),
                                          "http://127.0.0.1:" + port, "http://localhost:" + port,
                                          "http://[::1]:" + port};
  return std::find(own.begin(), own.end(), o) != own.end() ||
         std::find(config_.allowed_origins.begin(), config_.allowed_origins.end(), o) !=
             config_.allowed_origins.end();
}

bool is_loopback_peer(std::string_view remote) {
  std::string_view host;
  if (remote.starts_with('[')) {
    const std::size_t close = remote.find(']');
    if (close == std::string_view::npos) return false;
    host = remote.substr(1, close - 1);
  } else {
    host = remote.substr(0, remote.rfind(':'));
  }
  boost::system::error_code ec;
  const auto address = asio::ip::make_address(std::string(host), ec);
  return !ec && unmapped(address).is_loopback();
}

RouteGuard route_guard(std::shared_ptr<const AccessPolicy> policy) {
  return [policy = std::move(policy)](const HttpRequest& request, const std::string& pattern) {
    return policy->check(request, pattern);
  };
}

UpgradeHandler guard_upgrade(std::shared_ptr<const AccessPolicy> policy, UpgradeHandler inner) {
  return [policy = std::move(policy), inner = std::move(inner)](
             boost::beast::tcp_stream& stream,
             http::request<http::string_body>& message) -> std::optional<HttpResponse> {
    boost::system::error_code ec;
    const tcp::endpoint remote = stream.socket().remote_endpoint(ec);
    const tcp::endpoint local = stream.socket().local_endpoint(ec);
    if (ec) return json_error(400, "the connection is gone");
    HttpRequest request;
    request.method = str(message.method_string());
    request.target = str(message.target());
    request.remote = host_port(remote.address(), remote.port());
    for (const http::field f : {http::field::origin, http::field::authorization})
      if (const auto it = message.find(f); it != message.end())
        request.headers[lower(str(it->name_string()))] = str(it->value());
    if (auto token = query_value(request.target, "token")) request.query["token"] = std::move(*token);
    if (auto refusal = policy->check_upgrade(request, local)) return refusal;
    return inner(stream, message);
  };
}

}  // namespace testbed::server
