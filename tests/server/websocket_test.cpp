// Tests server/websocket_session.* and the upgrade hook of server/http_session.*: a real
// HttpServer + Telemetry on loopback (their io_context on a background thread) and Beast
// WebSocket clients, each on its own io_context with a hang guard on every operation.
// Counts and orders are asserted, never timing.
#include <gtest/gtest.h>

#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>
#include <chrono>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "server/http_server.h"
#include "server/telemetry.h"
#include "server/websocket_session.h"

namespace testbed::server {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using beast::error_code;
using nlohmann::json;
using namespace std::chrono_literals;

constexpr auto kHangGuard = 10s;  // generous: only there so a broken server cannot hang ctest

// A WebSocket client; every call runs its own io_context until the operation completes.
class WsClient {
 public:
  // `receive_buffer` > 0 shrinks the socket's receive buffer (a client that never reads
  // then stalls the server's writes quickly).
  explicit WsClient(std::uint16_t port, int receive_buffer = 0) : ws_(io_) {
    tcp::socket& socket = beast::get_lowest_layer(ws_).socket();
    socket.open(tcp::v4());
    if (receive_buffer > 0)
      socket.set_option(asio::socket_base::receive_buffer_size(receive_buffer));
    const tcp::endpoint endpoint(asio::ip::make_address("127.0.0.1"), port);
    ec = run([&](auto handler) { beast::get_lowest_layer(ws_).async_connect(endpoint, handler); });
  }

  error_code handshake(const std::string& target = "/ws") {
    return ec = run([&](auto h) { ws_.async_handshake(response, "127.0.0.1", target, h); });
  }

  // The next message, or nullopt with `ec` set.
  std::optional<json> read() {
    buffer_.clear();
    ec = run([&](auto h) { ws_.async_read(buffer_, h); });
    if (ec) return std::nullopt;
    return json::parse(beast::buffers_to_string(buffer_.data()));
  }

  // The next message of `type`, skipping others; nullopt on error.
  std::optional<json> read(const std::string& type) {
    for (;;) {
      auto m = read();
      if (!m || (*m)["type"] == type) return m;
    }
  }

  error_code write(const std::string& payload, bool binary = false) {
    ws_.binary(binary);
    return ec = run([&](auto h) { ws_.async_write(asio::buffer(payload), h); });
  }

  // Bytes straight onto the socket, past the WebSocket framing.
  error_code write_raw(const std::string& bytes) {
    return ec = run([&](auto h) {
             asio::async_write(beast::get_lowest_layer(ws_), asio::buffer(bytes), h);
           });
  }

  // Reads until the connection ends; the error that ended it.
  error_code read_until_closed() {
    while (read()) {
    }
    return ec;
  }

  error_code close() {
    return ec = run([&](auto h) { ws_.async_close(websocket::close_code::normal, h); });
  }

  websocket::close_reason reason() const { return ws_.reason(); }

  error_code ec;
  websocket::response_type response;

 private:
  template <class Start>
  error_code run(Start start) {
    error_code result = asio::error::would_block;
    beast::get_lowest_layer(ws_).expires_after(kHangGuard);
    start([&result](error_code e, auto&&...) { result = e; });
    io_.restart();
    io_.run();
    return result;
  }

  asio::io_context io_;
  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
};

class WebsocketTest : public ::testing::Test {
 protected:
  // Snapshots {"type": "snapshot", "n": 0, 1, ..., "pad": `padding` bytes}. With
  // `small_send_buffer`, the server's socket of each WebSocket client is shrunk as well.
  void start(TelemetryConfig config = {.rate_hz = 50}, WebsocketLimits limits = {},
             std::size_t padding = 0, bool small_send_buffer = false) {
    telemetry_ = std::make_shared<Telemetry>(
        io_, config,
        [this, padding] {
          return json{{"type", "snapshot"}, {"n", n_++}, {"pad", std::string(padding, 'x')}};
        },
        [] {
          return json{{"id", 1}, {"status", "running"}};
        });
    Router router;
    router.add("GET", "/api/ping", [](const HttpRequest&) { return json_response(200, {}); });
    router.upgrade("/ws", [small_send_buffer, next = websocket_upgrade_handler(telemetry_, limits)](
                              beast::tcp_stream& stream, http::request<http::string_body>& req) {
      if (small_send_buffer) stream.socket().set_option(asio::socket_base::send_buffer_size(8192));
      return next(stream, req);
    });
    server_.emplace(io_, tcp::endpoint(asio::ip::make_address("127.0.0.1"), 0), router);
    server_->start();
    telemetry_->start();
    thread_ = std::thread([this] { io_.run(); });
  }

  void TearDown() override {
    if (!thread_.joinable()) return;
    asio::post(io_, [this] {
      server_->stop();
      telemetry_->stop();
    });
    thread_.join();  // returns once every session has ended
  }

  // Runs f on the io thread and returns its result.
  template <class F>
  auto on_io(F f) {
    std::packaged_task<decltype(f())()> task(std::move(f));
    auto result = task.get_future();
    asio::post(io_, std::move(task));
    if (result.wait_for(kHangGuard) != std::future_status::ready)
      throw std::runtime_error("the io thread did not run the task");
    return result.get();
  }

  std::uint16_t port() const { return server_->port(); }
  std::size_t clients() {
    return on_io([this] { return telemetry_->clients(); });
  }

  asio::io_context io_;
  int n_ = 0;  // touched on the io thread only
  std::shared_ptr<Telemetry> telemetry_;
  std::optional<HttpServer> server_;
  std::thread thread_;
};

TEST_F(WebsocketTest, HelloThenSnapshotsInOrder) {
  start();
  WsClient c(port());
  ASSERT_FALSE(c.handshake()) << c.ec.message();
  EXPECT_EQ(c.response.result(), http::status::switching_protocols);
  EXPECT_EQ(c.response[http::field::server], "testbed-server");
  const auto hello = c.read();
  ASSERT_TRUE(hello) << c.ec.message();
  EXPECT_EQ((*hello)["type"], "hello");
  EXPECT_EQ((*hello)["rate_hz"], 50.0);
  EXPECT_EQ((*hello)["experiment"], json({{"id", 1}, {"status", "running"}}));
  ASSERT_FALSE((*hello)["history"].empty());  // Telemetry ticked when it started
  int last = (*hello)["history"].back()["n"];
  for (int i = 0; i < 20; ++i) {
    const auto s = c.read();
    ASSERT_TRUE(s) << c.ec.message();
    ASSERT_EQ((*s)["type"], "snapshot");
    EXPECT_GT((*s)["n"].get<int>(), last);  // newer each time (a stall may skip some)
    last = (*s)["n"];
  }
  EXPECT_EQ(clients(), 1u);
  EXPECT_FALSE(c.close());
}

TEST_F(WebsocketTest, EventPublishedAfterConnectArrives) {
  start();
  WsClient c(port());
  ASSERT_FALSE(c.handshake());
  ASSERT_TRUE(c.read("hello"));
  on_io([this] {
    telemetry_->publish_event({{"type", "event"}, {"kind", "started"}, {"experiment", 1}});
    return 0;
  });
  const auto e = c.read("event");
  ASSERT_TRUE(e) << c.ec.message();
  EXPECT_EQ((*e)["kind"], "started");
  EXPECT_EQ((*e)["experiment"], 1);
}

// The slow client never reads: its writes stall, its queue drops old snapshots; the fast
// client gets every event and fresh snapshots all along.
TEST_F(WebsocketTest, ASlowClientDoesNotHoldUpAFastOne) {
  start({.rate_hz = 100, .history_max = 2}, {}, 32 << 10, true);
  WsClient slow(port(), 4096);
  ASSERT_FALSE(slow.handshake());
  WsClient fast(port());
  ASSERT_FALSE(fast.handshake());
  ASSERT_TRUE(fast.read("hello"));
  int snapshots = 0;
  while (on_io([this] { return telemetry_->stats().dropped; }) == 0) {
    ASSERT_TRUE(fast.read("snapshot")) << fast.ec.message();
    ASSERT_LT(++snapshots, 3000) << "the slow client never stalled";
  }
  for (int i = 0; i < 20; ++i, ++snapshots) ASSERT_TRUE(fast.read("snapshot"));
  EXPECT_GT(snapshots, 20);
  EXPECT_EQ(clients(), 2u);  // slow, not gone: only snapshots were dropped
  on_io([this] {
    telemetry_->publish_event({{"type", "event"}, {"kind", "k"}});
    return 0;
  });
  ASSERT_TRUE(fast.read("event"));
}

TEST_F(WebsocketTest, AnOversizedMessageClosesOnlyThatClient) {
  start();
  WsClient good(port()), bad(port());
  ASSERT_FALSE(good.handshake());
  ASSERT_FALSE(bad.handshake());
  ASSERT_TRUE(good.read("hello"));
  ASSERT_TRUE(bad.read("hello"));
  EXPECT_FALSE(good.write(R"({"hello": "server"})"));  // text is ignored
  bad.write(std::string((64 << 10) + 1, 'x'));
  EXPECT_EQ(bad.read_until_closed(), websocket::error::closed);
  EXPECT_EQ(bad.reason().code, websocket::close_code::too_big);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(good.read("snapshot")) << good.ec.message();
  while (clients() != 1) ASSERT_TRUE(good.read());  // the bad one is unregistered soon
}

TEST_F(WebsocketTest, GarbageFramesAndBinaryMessagesCloseOnlyThatClient) {
  start();
  WsClient good(port()), garbage(port()), binary(port());
  for (WsClient* c : {&good, &garbage, &binary}) {
    ASSERT_FALSE(c->handshake());
    ASSERT_TRUE(c->read("hello"));
  }
  garbage.write_raw(
      "\x83\x80"
      "abcd");  // a whole frame header with a reserved opcode
  EXPECT_EQ(garbage.read_until_closed(), websocket::error::closed);
  EXPECT_EQ(garbage.reason().code, websocket::close_code::protocol_error);
  binary.write("\x01\x02", true);
  EXPECT_EQ(binary.read_until_closed(), websocket::error::closed);
  EXPECT_EQ(binary.reason().code, websocket::close_code::unknown_data);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(good.read("snapshot")) << good.ec.message();
  while (clients() != 1) ASSERT_TRUE(good.read());
}

TEST_F(WebsocketTest, PastTheClientLimitUpgradesGet503) {
  start({.rate_hz = 50, .max_clients = 2});
  WsClient a(port()), b(port());
  ASSERT_FALSE(a.handshake());
  ASSERT_FALSE(b.handshake());
  WsClient c(port());
  EXPECT_EQ(c.handshake(), websocket::error::upgrade_declined);
  EXPECT_EQ(c.response.result_int(), 503);
  EXPECT_NE(c.response.body().find("too many WebSocket clients"), std::string::npos);
  EXPECT_EQ(c.response[http::field::retry_after], "5");
  EXPECT_FALSE(a.close());
  for (;;) {  // a's slot frees once the server has seen its close
    WsClient d(port());
    if (!d.handshake()) break;
    ASSERT_EQ(d.response.result_int(), 503);
  }
}

TEST_F(WebsocketTest, OnlyUpgradesToTheRegisteredPathLeaveHttp) {
  start();
  WsClient other(port());
  EXPECT_EQ(other.handshake("/api/ping"), websocket::error::upgrade_declined);
  EXPECT_EQ(other.response.result_int(), 200);  // routed like any GET
  WsClient query(port());
  EXPECT_FALSE(query.handshake("/ws?since=0"));  // the query does not matter
  EXPECT_EQ(clients(), 1u);
}

TEST_F(WebsocketTest, PlainGetOfWsIsRoutedAsHttp) {
  start();
  tcp::iostream s("127.0.0.1", std::to_string(port()));
  s.expires_after(kHangGuard);
  s << "GET /ws HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n" << std::flush;
  std::string status;
  std::getline(s, status);
  EXPECT_EQ(status.substr(0, 12), "HTTP/1.1 404");
  EXPECT_EQ(clients(), 0u);
}

TEST_F(WebsocketTest, StoppingTelemetryEndsEveryClient) {
  start();
  WsClient a(port()), b(port());
  ASSERT_FALSE(a.handshake());
  ASSERT_FALSE(b.handshake());
  on_io([this] {
    telemetry_->stop();
    return 0;
  });
  EXPECT_TRUE(a.read_until_closed());
  EXPECT_TRUE(b.read_until_closed());
  EXPECT_EQ(clients(), 0u);
}

}  // namespace
}  // namespace testbed::server
