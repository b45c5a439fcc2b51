#include "server/websocket_session.h"

#include <iostream>
#include <optional>
#include <utility>

namespace testbed::server {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using beast::error_code;

WebsocketSession::WebsocketSession(beast::tcp_stream stream, std::weak_ptr<Telemetry> telemetry,
                                   const WebsocketLimits& limits)
    : ws_(std::move(stream)), telemetry_(std::move(telemetry)), queue_(limits.queue) {
  error_code ec;
  const auto peer = beast::get_lowest_layer(ws_).socket().remote_endpoint(ec);
  remote_ = ec ? std::string("?") : peer.address().to_string() + ":" + std::to_string(peer.port());
  // The WebSocket's own timeouts from here on; the HTTP read's deadline must go.
  beast::get_lowest_layer(ws_).expires_never();
  websocket::stream_base::timeout timeout;
  timeout.handshake_timeout = limits.handshake_timeout;
  timeout.idle_timeout = limits.idle_timeout;
  timeout.keep_alive_pings = true;
  ws_.set_option(timeout);
  ws_.set_option(websocket::stream_base::decorator(
      [](websocket::response_type& res) { res.set(http::field::server, "testbed-server"); }));
  ws_.read_message_max(limits.read_message_max);
  ws_.auto_fragment(false);  // one frame per message, written from the shared bytes
  ws_.text(true);
}

void WebsocketSession::run(http::request<http::string_body> request) {
  const auto telemetry = telemetry_.lock();
  if (!telemetry || !telemetry->add(shared_from_this())) return close();
  ws_.async_accept(request,
                   beast::bind_front_handler(&WebsocketSession::on_accept, shared_from_this()));
}

void WebsocketSession::on_accept(error_code ec) {
  if (ec) return fail(ec, "handshake");
  open_ = true;
  do_read();
  if (!writing_ && !queue_.empty()) do_write();
}

// ---- reading: nothing is expected yet --------------------------------------------------

void WebsocketSession::do_read() {
  ws_.async_read(buffer_,
                 beast::bind_front_handler(&WebsocketSession::on_read, shared_from_this()));
}

void WebsocketSession::on_read(error_code ec, std::size_t) {
  if (ec) return fail(ec, "read");
  buffer_.consume(buffer_.size());  // text messages are ignored for now
  if (ws_.got_binary()) return refuse_binary();
  do_read();
}

// Closing handshake with 1003; it waits for a write in flight, bounded by the idle timeout.
void WebsocketSession::refuse_binary() {
  closing_ = true;
  queue_.clear();
  unregister();
  ws_.async_close({websocket::close_code::unknown_data, "binary messages are not accepted"},
                  [self = shared_from_this()](error_code) {});
}

// ---- writing: one message in flight ----------------------------------------------------

void WebsocketSession::send(SharedMessage message, bool is_event) {
  if (closing_) return;
  if (queue_.push(std::move(message), is_event) == SendQueue::Push::kOverflow) {
    std::cerr << "websocket " << remote_ << ": " << queue_.size()
              << " messages waiting: too slow, disconnected\n";
    return close();
  }
  if (open_ && !writing_) do_write();
}

void WebsocketSession::do_write() {
  writing_ = queue_.pop();
  ws_.async_write(asio::buffer(*writing_),
                  beast::bind_front_handler(&WebsocketSession::on_write, shared_from_this()));
}

void WebsocketSession::on_write(error_code ec, std::size_t) {
  writing_.reset();
  if (ec) return fail(ec, "write");
  if (!closing_ && !queue_.empty()) do_write();
}

// ---- ending ----------------------------------------------------------------------------

void WebsocketSession::close() {
  closing_ = true;
  queue_.clear();
  unregister();
  beast::get_lowest_layer(ws_).close();
}

void WebsocketSession::unregister() {
  if (const auto telemetry = std::exchange(telemetry_, {}).lock()) telemetry->remove(this);
}

// Disconnects, timeouts and close() are the normal ends; the rest (an oversized message,
// a protocol violation) is logged. Either way this connection, and only it, is closed.
void WebsocketSession::fail(error_code ec, const char* what) {
  const bool normal = ec == asio::error::operation_aborted || ec == websocket::error::closed ||
                      ec == beast::error::timeout || ec == asio::error::eof ||
                      ec == asio::error::connection_reset || ec == asio::error::broken_pipe ||
                      ec == asio::error::bad_descriptor || ec == asio::error::not_connected;
  if (!normal && !closing_)
    std::cerr << "websocket " << remote_ << ": " << what << ": " << ec.message() << '\n';
  close();
}

UpgradeHandler websocket_upgrade_handler(const std::shared_ptr<Telemetry>& telemetry,
                                         WebsocketLimits limits) {
  limits.queue.validate();
  return [weak = std::weak_ptr<Telemetry>(telemetry), limits](
             beast::tcp_stream& stream,
             http::request<http::string_body>& request) -> std::optional<HttpResponse> {
    const auto t = weak.lock();
    if (!t || t->full()) {
      HttpResponse refusal = json_error(503, t ? "too many WebSocket clients (at most " +
                                                     std::to_string(t->config().max_clients) + ")"
                                               : std::string("the telemetry feed has stopped"));
      refusal.headers.emplace_back("Retry-After", "5");
      return refusal;
    }
    std::make_shared<WebsocketSession>(std::move(stream), weak, limits)->run(std::move(request));
    return std::nullopt;
  };
}

}  // namespace testbed::server
