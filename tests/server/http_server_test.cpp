// Tests server/http_server.* and server/http_session.* on a real HttpServer on loopback (its
// io_context on a background thread) driven by a small Beast client: whole replies, limits,
// errors, connection handling and Expect: 100-continue. The Router alone is tested in
// http_router_test.cpp; async and streamed replies in http_stream_test.cpp.
#include "server/http_server.h"
#include "server/bind_error.h"

#include <gtest/gtest.h>

#include <optional>
#include <stdexcept>
#include <string>

#include "tests/server/http_test_client.h"

namespace testbed::server {
namespace {

using namespace test;  // the shared client, fixture and helpers: http_test_client.h

// ---- whole replies, limits and connections ---------------------------------------------

TEST_F(HttpServerTest, PingReturnsJsonWithStandardHeaders) {
  start();
  ASSERT_NE(port(), 0);
  Client client(port());
  ASSERT_FALSE(client.connect_ec) << client.connect_ec.message();
  const Reply r = client.get("/api/ping");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 200u);
  EXPECT_EQ(r.body(), json({{"pong", true}}));
  EXPECT_EQ(r.header(http::field::server), "testbed-server");
  EXPECT_EQ(r.header(http::field::content_type), "application/json");
  EXPECT_EQ(r.header(http::field::content_length), std::to_string(r.res.body().size()));
  EXPECT_EQ(r.header(http::field::cache_control), "no-store");
}

TEST_F(HttpServerTest, EchoesPostedJson) {
  start();
  Client client(port());
  const json sent = {{"agents", {1, 2, 3}}, {"name", "line"}};
  const Reply r = client.send(http::verb::post, "/api/echo", sent.dump(),
                              {{"Content-Type", "application/json"}});
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 200u);
  EXPECT_EQ(r.body(), sent);
}

TEST_F(HttpServerTest, PathParamsAndDecodedQuery) {
  start();
  Client client(port());
  EXPECT_EQ(client.get("/api/items/17").body(), json({{"id", "17"}}));
  const Reply r = client.get("/api/query?who=robot%201&note=a+b");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.body(),
            json({{"path", "/api/query"}, {"query", {{"who", "robot 1"}, {"note", "a b"}}}}));
}

TEST_F(HttpServerTest, FillsLowerCaseHeadersAndRemote) {
  start();
  Client client(port());
  const Reply r = client.send(http::verb::get, "/api/request", "", {{"X-Robot-Name", "r1"}});
  ASSERT_FALSE(r.ec) << r.ec.message();
  const json body = r.body();
  EXPECT_EQ(body["headers"]["x-robot-name"], "r1");
  EXPECT_EQ(body["headers"]["host"], "127.0.0.1");
  EXPECT_TRUE(body["remote"].get<std::string>().starts_with("127.0.0.1:")) << body;
}

TEST_F(HttpServerTest, UnknownPathIs404AndWrongMethodIs405WithAllow) {
  start();
  Client client(port());
  const Reply missing = client.get("/x");
  EXPECT_EQ(missing.res.result_int(), 404u);
  EXPECT_EQ(missing.body(), json({{"error", "no route for GET /x"}}));
  const Reply wrong = client.send(http::verb::delete_, "/api/items/3");
  EXPECT_EQ(wrong.res.result_int(), 405u);
  EXPECT_EQ(wrong.header(http::field::allow), "GET, POST");
  EXPECT_TRUE(wrong.body().contains("error"));
  EXPECT_EQ(wrong.header(http::field::cache_control), "no-store");
}

TEST_F(HttpServerTest, ThrowingHandlerIs500AndTheConnectionStaysUsable) {
  start();
  Client client(port());
  const Reply r = client.get("/api/throw");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 500u);
  EXPECT_EQ(r.body(), json({{"error", "boom"}}));
  EXPECT_EQ(client.get("/api/ping").res.result_int(), 200u);
}

TEST_F(HttpServerTest, KeepAliveServesTwoRequestsOnOneConnection) {
  start();
  Client client(port());
  const Reply first = client.get("/api/ping");
  ASSERT_FALSE(first.ec) << first.ec.message();
  EXPECT_TRUE(first.res.keep_alive());
  const Reply second = client.get("/api/items/2");
  ASSERT_FALSE(second.ec) << second.ec.message();
  EXPECT_EQ(second.body(), json({{"id", "2"}}));
  EXPECT_TRUE(on_io_thread([this] { return server_->open_sessions(); }) == 1u);
}

TEST_F(HttpServerTest, PipelinedRequestsAreAnsweredInOrder) {
  start();
  Client client(port());
  ASSERT_FALSE(
      client.write_raw("GET /api/items/1 HTTP/1.1\r\nHost: x\r\n\r\n"
                       "GET /api/items/2 HTTP/1.1\r\nHost: x\r\n\r\n"));
  EXPECT_EQ(client.read().body(), json({{"id", "1"}}));
  EXPECT_EQ(client.read().body(), json({{"id", "2"}}));
}

TEST_F(HttpServerTest, BodyAboveLimitIs413ThenClose) {
  HttpLimits limits;
  limits.max_body = 16;
  start(limits);
  Client client(port());
  const Reply r = client.send(http::verb::post, "/api/echo", std::string(1000, 'x'));
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 413u);
  EXPECT_TRUE(r.body().contains("error"));
  EXPECT_FALSE(r.res.keep_alive());
  EXPECT_TRUE(closed_by_server(client.read().ec));
  EXPECT_EQ(Client(port()).send(http::verb::post, "/api/echo", "[1]").body(), json({1}));
}

TEST_F(HttpServerTest, HugeHeaderIs431ThenClose) {
  HttpLimits limits;
  limits.max_header = 1024;
  start(limits);
  Client client(port());
  const Reply r =
      client.send(http::verb::get, "/api/ping", "", {{"X-Big", std::string(32 << 10, 'a')}});
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 431u);
  EXPECT_TRUE(r.body().contains("error"));
  EXPECT_TRUE(closed_by_server(client.read().ec));
  expect_still_serving();
}

TEST_F(HttpServerTest, GarbageIs400ThenClose) {
  start();
  Client client(port());
  ASSERT_FALSE(client.write_raw("hello\r\n\r\n"));
  const Reply r = client.read();
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 400u);
  EXPECT_TRUE(r.body().contains("error"));
  EXPECT_EQ(r.header(http::field::server), "testbed-server");
  EXPECT_TRUE(closed_by_server(client.read().ec));
  expect_still_serving();
}

TEST_F(HttpServerTest, BadPercentEscapeIs400) {
  start();
  Client client(port());
  const Reply r = client.get("/api/items/%zz");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 400u);
  EXPECT_TRUE(r.body().contains("error"));
  EXPECT_EQ(client.get("/api/query?a=%4").res.result_int(), 400u);
  expect_still_serving();
}

// The admission policy itself: http_admission_test.cpp. Here, that the server carries it out.
TEST_F(HttpServerTest, AtTheCapTheOldestIdleConnectionMakesRoom) {
  HttpLimits limits;
  limits.max_connections = 2;
  limits.reserve = 0;
  start(limits);
  Client first(port());
  ASSERT_EQ(first.get("/api/ping").res.result_int(), 200u);  // both sessions now exist, idle
  Client second(port());
  ASSERT_EQ(second.get("/api/ping").res.result_int(), 200u);
  Client third(port());
  const Reply served = third.get("/api/ping");
  ASSERT_FALSE(served.ec) << served.ec.message();
  EXPECT_EQ(served.res.result_int(), 200u);
  EXPECT_TRUE(closed_by_server(first.read().ec)) << "the oldest idle one was not evicted";
  EXPECT_EQ(second.get("/api/ping").res.result_int(), 200u);
  EXPECT_EQ(on_io_thread([this] { return server_->counters().evicted; }), 1u);
}

TEST_F(HttpServerTest, WhenEveryConnectionIsBusyOnlyEstopIsServedFromTheReserve) {
  HttpLimits limits;
  limits.max_connections = 3;
  limits.reserve = 1;
  start(limits);
  Client busy1(port()), busy2(port());
  ASSERT_FALSE(busy1.write_raw("GET /api/held HTTP/1.1\r\nHost: x\r\n\r\n"));
  HttpReply held1 = take_held();
  ASSERT_FALSE(busy2.write_raw("GET /api/held HTTP/1.1\r\nHost: x\r\n\r\n"));
  HttpReply held2 = take_held();  // both ordinary slots busy, never evicted
  Client other(port());
  const Reply refused = other.get("/api/ping");
  ASSERT_FALSE(refused.ec) << refused.ec.message();
  EXPECT_EQ(refused.res.result_int(), 503u);
  EXPECT_TRUE(refused.body().contains("error"));
  EXPECT_TRUE(closed_by_server(other.read().ec));
  Client estop(port());
  const Reply r = estop.send(http::verb::post, "/api/estop");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 200u);
  EXPECT_EQ(r.body(), json({{"estop", true}}));
  EXPECT_FALSE(r.res.keep_alive()) << "a reserved slot serves one request";
  held1(json_response(200, {{"held", 1}}));
  held2(json_response(200, {{"held", 2}}));
  EXPECT_EQ(busy1.read().res.result_int(), 200u);
  EXPECT_EQ(busy2.read().res.result_int(), 200u);
  const HttpCounters c = on_io_thread([this] { return server_->counters(); });
  EXPECT_EQ(c.reserved, 2u);
  EXPECT_EQ(c.refused, 0u);
}

TEST_F(HttpServerTest, PastTheReserveAConnectionIs503Unread) {
  HttpLimits limits;
  limits.max_connections = 2;
  limits.reserve = 1;
  limits.reserved_for = {"POST /api/estop", "GET /api/held"};  // so a reserved one stays busy
  start(limits);
  Client ordinary(port());
  ASSERT_FALSE(ordinary.write_raw("GET /api/held HTTP/1.1\r\nHost: x\r\n\r\n"));
  HttpReply held1 = take_held();
  Client reserved(port());  // connected once the first is busy: else it would evict it
  ASSERT_FALSE(reserved.write_raw("GET /api/held HTTP/1.1\r\nHost: x\r\n\r\n"));
  HttpReply held2 = take_held();  // every connection busy, the reserve used
  Client third(port());
  const Reply refused = third.read();  // answered at once, before any request
  ASSERT_FALSE(refused.ec) << refused.ec.message();
  EXPECT_EQ(refused.res.result_int(), 503u);
  EXPECT_EQ(refused.header(http::field::retry_after), "1");
  EXPECT_TRUE(refused.body().contains("error"));
  held1(json_response(200, {{"held", 1}}));
  held2(json_response(200, {{"held", 2}}));
  EXPECT_EQ(ordinary.read().res.result_int(), 200u);
  EXPECT_EQ(reserved.read().res.result_int(), 200u);
  EXPECT_EQ(on_io_thread([this] { return server_->counters().refused; }), 1u);
  expect_still_serving();
}

TEST_F(HttpServerTest, AHeaderTrickledSlowerThanTheHeaderTimeoutIsClosed) {
  HttpLimits limits;
  limits.header_timeout_s = 1;  // the idle timeout stays 60 s, past the hang guard
  start(limits);
  Client slow(port());
  ASSERT_FALSE(slow.write_raw("GET /api/ping HTTP/1.1\r\nHost: x\r\nX-Slow: a"));
  EXPECT_TRUE(closed_by_server(slow.read().ec)) << "a header still incomplete was kept";
  // A kept-alive connection waits for its next request the idle timeout, not the header's:
  // its next request, sent whole, is served.
  Client kept(port());
  ASSERT_EQ(kept.get("/api/ping").res.result_int(), 200u);
  EXPECT_EQ(kept.get("/api/ping").res.result_int(), 200u);
}

TEST_F(HttpServerTest, IdleConnectionIsClosedAfterTheTimeout) {
  HttpLimits limits;
  limits.idle_timeout_s = 1;
  start(limits);
  Client client(port());
  ASSERT_EQ(client.get("/api/ping").res.result_int(), 200u);
  EXPECT_TRUE(closed_by_server(client.read().ec));  // the server gives up before kHangGuard
}

TEST_F(HttpServerTest, StopClosesOpenConnectionsAndRunReturns) {
  start();
  Client idle(port());
  ASSERT_EQ(idle.get("/api/ping").res.result_int(), 200u);
  Client half(port());
  ASSERT_FALSE(half.write_raw("POST /api/echo HTTP/1.1\r\nContent-Length: 10\r\n\r\n[1"));
  ASSERT_TRUE(wait_for_open_sessions(2));
  stop_and_join();
  EXPECT_TRUE(closed_by_server(idle.read().ec));
  EXPECT_FALSE(half.read().ec == error_code{});
}

TEST_F(HttpServerTest, BindingAPortInUseThrows) {
  start();
  asio::io_context other;
  const tcp::endpoint taken(asio::ip::make_address("127.0.0.1"), port());
  EXPECT_THROW(HttpServer(other, taken, make_router()), BindError);  // naming socket and port
}

TEST_F(HttpServerTest, PatchIsRouted) {
  start();
  Client client(port());
  const Reply r = client.send(http::verb::patch, "/api/robots/3", R"({"speed": 0.5})",
                              {{"Content-Type", "application/json"}});
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 200u);
  EXPECT_EQ(r.body(), json({{"id", "3"}, {"patch", {{"speed", 0.5}}}}));
}

// ---- Expect: 100-continue -------------------------------------------------------------

TEST_F(HttpServerTest, ExpectContinueIsAnsweredBeforeTheBodyIsSent) {
  start();
  Client client(port());
  const std::string body = R"({"big": true})";
  ASSERT_FALSE(client.write_raw("POST /api/echo HTTP/1.1\r\nHost: x\r\nContent-Length: " +
                                std::to_string(body.size()) + "\r\nExpect: 100-continue\r\n\r\n"));
  const Reply go_on = client.read();  // would hang (to kHangGuard) without the 100
  ASSERT_FALSE(go_on.ec) << go_on.ec.message();
  EXPECT_EQ(go_on.res.result(), http::status::continue_);
  ASSERT_FALSE(client.write_raw(body));
  const Reply r = client.read();
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 200u);
  EXPECT_EQ(r.body(), json({{"big", true}}));
  EXPECT_EQ(client.get("/api/ping").res.result_int(), 200u);  // and the connection goes on
}

TEST_F(HttpServerTest, ExpectContinueWithABodyAboveTheLimitIs413WithoutContinue) {
  HttpLimits limits;
  limits.max_body = 16;
  start(limits);
  Client client(port());
  ASSERT_FALSE(
      client.write_raw("POST /api/echo HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n"
                       "Expect: 100-continue\r\n\r\n"));
  const Reply r = client.read();
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 413u);
  EXPECT_TRUE(closed_by_server(client.read().ec));
}

TEST(HttpServerLimitsTest, RejectsZeroLimits) {
  asio::io_context io;
  const tcp::endpoint any(asio::ip::make_address("127.0.0.1"), 0);
  HttpLimits no_connections;
  no_connections.max_connections = 0;
  EXPECT_THROW(HttpServer(io, any, Router{}, no_connections), std::invalid_argument);
  HttpLimits no_timeout;
  no_timeout.idle_timeout_s = 0;
  EXPECT_THROW(HttpServer(io, any, Router{}, no_timeout), std::invalid_argument);
  HttpLimits no_header_timeout;
  no_header_timeout.header_timeout_s = 0;
  EXPECT_THROW(HttpServer(io, any, Router{}, no_header_timeout), std::invalid_argument);
  HttpLimits all_reserve;
  all_reserve.max_connections = 16;  // reserve 16: no ordinary slot left
  EXPECT_THROW(HttpServer(io, any, Router{}, all_reserve), std::invalid_argument);
}

}  // namespace
}  // namespace testbed::server
