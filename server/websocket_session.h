// One WebSocket client of the telemetry feed (cf. Beast chat-multi's websocket_session):
// takes over the connection of an HTTP upgrade request for /ws, answers the handshake,
// then writes what Telemetry sends it, one write in flight, from its own bounded queue
// (SendQueue: the oldest snapshot is dropped when the client is slow, never an event). It
// reads continuously: text messages are ignored for now; a binary message, a message over
// read_message_max, a protocol violation or a peer silent past idle_timeout ends this one
// connection. Everything runs on the io thread.
#pragma once

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "server/http_server.h"
#include "server/send_queue.h"
#include "server/telemetry.h"

namespace testbed::server {

struct WebsocketLimits {
  std::size_t read_message_max = 64 << 10;     // larger incoming messages close it
  SendQueueLimits queue;                       // per-client outgoing queue
  std::chrono::seconds handshake_timeout{10};  // to finish the upgrade
  std::chrono::seconds idle_timeout{30};       // pings at half; silence past it closes
};

class WebsocketSession : public TelemetrySink,
                         public std::enable_shared_from_this<WebsocketSession> {
 public:
  WebsocketSession(boost::beast::tcp_stream stream, std::weak_ptr<Telemetry> telemetry,
                   const WebsocketLimits& limits);
  // Registers with Telemetry (hello is queued first) and answers the upgrade. Unregistered
  // (and closed) when Telemetry is full or gone.
  void run(boost::beast::http::request<boost::beast::http::string_body> request);

  void send(SharedMessage message, bool is_event) override;
  std::uint64_t dropped() const override { return queue_.dropped(); }
  void close() override;  // at once: pending operations end with operation_aborted

 private:
  using error_code = boost::system::error_code;
  void on_accept(error_code ec);
  void do_read();
  void on_read(error_code ec, std::size_t bytes);
  void do_write();
  void on_write(error_code ec, std::size_t bytes);
  void refuse_binary();
  void fail(error_code ec, const char* what);
  void unregister();

  boost::beast::websocket::stream<boost::beast::tcp_stream> ws_;
  std::weak_ptr<Telemetry> telemetry_;
  std::string remote_;
  boost::beast::flat_buffer buffer_;
  SendQueue queue_;
  SharedMessage writing_;  // the message being written (not in queue_)
  bool open_ = false;      // the handshake is done
  bool closing_ = false;   // no more writes
};

// The upgrade handler for Router::upgrade("/ws", ...): a WebsocketSession per connection
// while Telemetry has room, else 503 {"error"} with Retry-After. Holds Telemetry weakly.
// The sessions belong to Telemetry, not to the HttpServer: HttpServer::stop() leaves them
// open, Telemetry::stop() ends them.
UpgradeHandler websocket_upgrade_handler(const std::shared_ptr<Telemetry>& telemetry,
                                         WebsocketLimits limits = {});

}  // namespace testbed::server
