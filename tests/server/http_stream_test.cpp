// Tests server/http_session.* on a real HttpServer on loopback: async handlers (replies from
// other threads, ordering, timeouts) and streamed bodies (generators on the worker pool,
// chunked encoding, clients closing mid-stream). Fixture and client: http_test_client.h.
#include <gtest/gtest.h>

#include <optional>
#include <set>
#include <string>
#include <thread>

#include "server/http_server.h"
#include "tests/server/http_test_client.h"

namespace testbed::server {
namespace {

using namespace test;  // the shared client, fixture and helpers: http_test_client.h

// ---- async handlers -------------------------------------------------------------------

TEST_F(HttpServerTest, AsyncReplyFromAnotherThreadArrives) {
  start();
  Client client(port());
  const Reply r = client.get("/api/async/7");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 200u);
  EXPECT_EQ(r.body(), json({{"id", "7"}}));
  EXPECT_EQ(r.header(http::field::content_length), std::to_string(r.res.body().size()));
}

TEST_F(HttpServerTest, AsyncAndSyncRepliesKeepTheOrderOfPipelinedRequests) {
  start();
  Client client(port());
  ASSERT_FALSE(
      client.write_raw("GET /api/async/1 HTTP/1.1\r\nHost: x\r\n\r\n"
                       "GET /api/items/2 HTTP/1.1\r\nHost: x\r\n\r\n"
                       "GET /api/async/3 HTTP/1.1\r\nHost: x\r\n\r\n"));
  EXPECT_EQ(client.read().body(), json({{"id", "1"}}));
  EXPECT_EQ(client.read().body(), json({{"id", "2"}}));
  EXPECT_EQ(client.read().body(), json({{"id", "3"}}));
  const Reply fourth = client.get("/api/async/4");
  EXPECT_EQ(fourth.body(), json({{"id", "4"}}));
  EXPECT_TRUE(fourth.res.keep_alive());
  EXPECT_EQ(on_io_thread([this] { return server_->open_sessions(); }), 1u);
}

TEST_F(HttpServerTest, SecondCallOfAReplyIsIgnored) {
  start();
  Client client(port());
  ASSERT_FALSE(client.write_raw("GET /api/held HTTP/1.1\r\nHost: x\r\n\r\n"));
  const HttpReply reply = take_held();
  std::thread first([&] { reply(json_response(200, {{"n", 1}})); });
  first.join();
  const Reply r = client.read();
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.body(), json({{"n", 1}}));
  std::thread second([&] { reply(json_response(200, {{"n", 2}})); });
  second.join();
  EXPECT_EQ(client.get("/api/ping").body(), json({{"pong", true}}));  // not {"n": 2}
}

TEST_F(HttpServerTest, ReplyNeverCalledIs500AfterTheTimeoutAndLeaksNothing) {
  HttpLimits limits;
  limits.idle_timeout_s = 1;
  start(limits);
  Client client(port());
  ASSERT_FALSE(client.write_raw("GET /api/held HTTP/1.1\r\nHost: x\r\n\r\n"));
  const HttpReply reply = take_held();  // kept, never called in time
  const Reply r = client.read();
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 500u);
  EXPECT_TRUE(r.body().contains("error"));
  EXPECT_FALSE(r.res.keep_alive());
  EXPECT_TRUE(closed_by_server(client.read().ec));
  EXPECT_TRUE(wait_for_open_sessions(0));  // the kept reply does not hold the session
  reply(json_response(200, {}));           // too late: dropped
  expect_still_serving();
}

TEST_F(HttpServerTest, AsyncHandlerExceptionIs500AndTheConnectionStaysUsable) {
  start();
  Client client(port());
  const Reply r = client.get("/api/async-throw");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 500u);
  EXPECT_EQ(r.body(), json({{"error", "async boom"}}));
  EXPECT_EQ(client.get("/api/async/5").body(), json({{"id", "5"}}));
}

// ---- streamed bodies ------------------------------------------------------------------

TEST_F(HttpServerTest, StreamedBodyArrivesCompleteAndInOrderWithChunkedEncoding) {
  start({}, true);
  Client client(port());
  constexpr std::size_t kSize = 5 << 20;
  const Reply r = client.get("/api/stream?size=" + std::to_string(kSize) + "&chunk=65536");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 200u);
  EXPECT_TRUE(r.res.chunked());
  EXPECT_EQ(r.header(http::field::content_length), "");
  EXPECT_EQ(r.header(http::field::content_type), "application/octet-stream");
  ASSERT_EQ(r.res.body().size(), kSize);
  // Not EXPECT_EQ: no 5 MiB diff on failure.
  EXPECT_TRUE(r.res.body() == generated(kSize));
  EXPECT_EQ(generator_calls_.load(), kSize / 65536 + 1);  // + the empty second piece
  EXPECT_TRUE(eventually([this] { return generators_released(); }));
  EXPECT_EQ(client.get("/api/ping").res.result_int(), 200u);  // keep-alive after the stream
}

TEST_F(HttpServerTest, GeneratorRunsOnTheWorkerPool) {
  start({}, true);
  Client client(port());
  ASSERT_EQ(client.get("/api/stream?size=300000&chunk=1000").res.body().size(), 300000u);
  const std::set<std::thread::id> threads = generator_threads();
  ASSERT_FALSE(threads.empty());
  EXPECT_EQ(threads.count(thread_.get_id()), 0u);
  EXPECT_EQ(threads.count(std::this_thread::get_id()), 0u);
}

TEST_F(HttpServerTest, WithoutWorkersTheGeneratorRunsOnTheIoThread) {
  start();
  Client client(port());
  const Reply r = client.get("/api/stream?size=1000&chunk=100");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.body(), generated(1000));
  EXPECT_EQ(generator_threads(), std::set<std::thread::id>{thread_.get_id()});
}

TEST_F(HttpServerTest, EmptyStreamedBodyIsJustTheLastChunk) {
  start({}, true);
  Client client(port());
  const Reply r = client.get("/api/stream?size=0");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_TRUE(r.res.chunked());
  EXPECT_EQ(r.res.body(), "");
}

TEST_F(HttpServerTest, StreamedBodyToAnHttp10ClientEndsWithTheConnection) {
  start({}, true);
  Client client(port());
  ASSERT_FALSE(client.write_raw("GET /api/stream?size=200000 HTTP/1.0\r\n\r\n"));
  const Reply r = client.read();
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_FALSE(r.res.chunked());
  EXPECT_EQ(r.header(http::field::content_length), "");
  EXPECT_TRUE(r.res.body() == generated(200000));  // complete: the server closed after it
}

TEST_F(HttpServerTest, ClientClosingMidStreamStopsAndReleasesTheGenerator) {
  start({}, true);
  constexpr std::size_t kSize = std::size_t{1} << 30;  // 16384 pieces of 64 KiB
  std::optional<Client> client(port());
  ASSERT_FALSE(client->write_raw("GET /api/stream?size=" + std::to_string(kSize) +
                                 " HTTP/1.1\r\nHost: x\r\n\r\n"));
  ASSERT_FALSE(client->read_bytes(100000));
  client.reset();  // with unread data: the server's next write fails
  ASSERT_TRUE(eventually([this] { return generators_released(); }));
  EXPECT_LT(generator_calls_.load(), kSize / 65536 / 4) << "the generator ran on after the close";
  EXPECT_TRUE(wait_for_open_sessions(0));
  expect_still_serving();
}

TEST_F(HttpServerTest, GeneratorThrowingAtOnceIs500) {
  start({}, true);
  Client client(port());
  const Reply r = client.get("/api/stream?size=1000&throw_at=1");
  ASSERT_FALSE(r.ec) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 500u);
  EXPECT_EQ(r.body(), json({{"error", "generator failed"}}));
  EXPECT_TRUE(eventually([this] { return generators_released(); }));
  EXPECT_EQ(client.get("/api/ping").res.result_int(), 200u);
}

TEST_F(HttpServerTest, GeneratorThrowingMidStreamClosesTheConnection) {
  start({}, true);
  Client client(port());
  const Reply r = client.get("/api/stream?size=1000000&chunk=1000&throw_at=4");
  // The server closed without the last chunk. (No second read: with Boost 1.74 an async
  // read after one that saw end of file waits for its timeout.)
  EXPECT_EQ(r.ec, http::error::partial_message) << r.ec.message();
  EXPECT_EQ(r.res.result_int(), 200u);
  EXPECT_TRUE(eventually([this] { return generators_released(); }));
  expect_still_serving();
}

TEST_F(HttpServerTest, StopDuringAStreamReleasesTheGenerator) {
  start({}, true);
  Client client(port());
  ASSERT_FALSE(client.write_raw("GET /api/stream?size=1073741824 HTTP/1.1\r\nHost: x\r\n\r\n"));
  ASSERT_FALSE(client.read_bytes(1000));  // streaming; the client reads no more
  stop_and_join();
  workers_->join();
  EXPECT_TRUE(generators_released());
}

}  // namespace
}  // namespace testbed::server
