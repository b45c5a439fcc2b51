// Tests server/http_server.*: the Router on its own, then a real HttpServer on loopback
// (its io_context on a background thread) driven by a small Beast client.
#include "server/http_server.h"

#include <gtest/gtest.h>

#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <future>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>

namespace testbed::server {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using beast::error_code;
using nlohmann::json;
using namespace std::chrono_literals;

constexpr auto kHangGuard = 10s;  // generous: only there so a broken server cannot hang ctest

HttpResponse echo(const HttpRequest& request) {
  json body = json::parse(request.body, nullptr, false);
  if (body.is_discarded()) return json_error(400, "body is not JSON");
  return json_response(200, body);
}

Router make_router() {
  Router router;
  router.add("GET", "/api/ping", [](const HttpRequest&) {
    return json_response(200, {{"pong", true}});
  });
  router.add("POST", "/api/echo", echo);
  router.add("GET", "/api/items/{id}", [](const HttpRequest& r) {
    return json_response(200, {{"id", r.params.at("id")}});
  });
  router.add("POST", "/api/items/{id}", [](const HttpRequest& r) {
    return json_response(200, {{"id", r.params.at("id")}, {"updated", true}});
  });
  router.add("GET", "/api/items/current", [](const HttpRequest&) {
    return json_response(200, {{"current", true}});
  });
  router.add("GET", "/api/query", [](const HttpRequest& r) {
    return json_response(200, {{"path", r.path}, {"query", r.query}});
  });
  router.add("GET", "/api/request", [](const HttpRequest& r) {
    return json_response(200, {{"headers", r.headers}, {"remote", r.remote}});
  });
  router.add("GET", "/api/throw",
             [](const HttpRequest&) -> HttpResponse { throw std::runtime_error("boom"); });
  return router;
}

HttpRequest request(const std::string& method, const std::string& target) {
  HttpRequest r;
  r.method = method;
  r.target = target;
  return r;
}

json body_of(const HttpResponse& response) { return json::parse(response.body); }

// ---- Router without sockets -----------------------------------------------------------

TEST(JsonResponseTest, ErrorHasMessageAndJsonContentType) {
  const HttpResponse r = json_error(418, "teapot");
  EXPECT_EQ(r.status, 418);
  EXPECT_EQ(r.content_type, "application/json");
  EXPECT_EQ(body_of(r), json({{"error", "teapot"}}));
  EXPECT_NO_THROW(json_error(400, "bad \xff byte"));  // invalid UTF-8 is replaced, not thrown
}

TEST(RouterTest, CapturesPathParamsAndPrefersLiteralSegments) {
  const Router router = make_router();
  HttpRequest r = request("GET", "/api/items/42");
  EXPECT_EQ(body_of(router.dispatch(r)), json({{"id", "42"}}));
  EXPECT_EQ(r.params.at("id"), "42");
  HttpRequest current = request("GET", "/api/items/current");
  EXPECT_EQ(body_of(router.dispatch(current)), json({{"current", true}}));
  HttpRequest empty = request("GET", "/api/items/");
  EXPECT_EQ(router.dispatch(empty).status, 404);  // a capture needs a non-empty segment
}

TEST(RouterTest, UnknownPathIs404NamingMethodAndPath) {
  HttpRequest r = request("GET", "/x");
  const HttpResponse response = make_router().dispatch(r);
  EXPECT_EQ(response.status, 404);
  EXPECT_EQ(body_of(response), json({{"error", "no route for GET /x"}}));
}

TEST(RouterTest, WrongMethodIs405WithAllowListingThePathsMethods) {
  HttpRequest r = request("DELETE", "/api/items/7");
  const HttpResponse response = make_router().dispatch(r);
  EXPECT_EQ(response.status, 405);
  ASSERT_EQ(response.headers.size(), 1u);
  EXPECT_EQ(response.headers[0], (std::pair<std::string, std::string>{"Allow", "GET, POST"}));
  EXPECT_TRUE(body_of(response).contains("error"));
  HttpRequest head = request("HEAD", "/api/ping");  // HEAD is not special
  EXPECT_EQ(make_router().dispatch(head).status, 405);
}

TEST(RouterTest, HandlerExceptionIs500WithItsMessage) {
  HttpRequest r = request("GET", "/api/throw");
  const HttpResponse response = make_router().dispatch(r);
  EXPECT_EQ(response.status, 500);
  EXPECT_EQ(body_of(response), json({{"error", "boom"}}));
}

TEST(RouterTest, DecodesPathAndQuery) {
  HttpRequest r = request("GET", "/api/%71uery?name=a%20b+c&flag&x=%2B&&sp%61ce+key=1");
  const HttpResponse response = make_router().dispatch(r);
  ASSERT_EQ(response.status, 200) << response.body;
  EXPECT_EQ(r.path, "/api/query");
  const std::map<std::string, std::string> expected{
      {"name", "a b c"}, {"flag", ""}, {"x", "+"}, {"space key", "1"}};
  EXPECT_EQ(r.query, expected);
  HttpRequest encoded_slash = request("GET", "/api/items/a%2Fb");  // decoded within the segment
  EXPECT_EQ(body_of(make_router().dispatch(encoded_slash)), json({{"id", "a/b"}}));
}

TEST(RouterTest, MalformedPercentEscapeIs400) {
  for (const char* target : {"/api/ping%", "/api/items/%4", "/api/%zzing", "/api/query?a=%g1",
                             "/api/query?%=1", "/api/query?a=1%"}) {
    HttpRequest r = request("GET", target);
    const HttpResponse response = make_router().dispatch(r);
    EXPECT_EQ(response.status, 400) << target;
    EXPECT_TRUE(body_of(response).contains("error")) << target;
  }
}

TEST(RouterTest, PathWithoutTargetIsUsedAsGiven) {
  HttpRequest r;
  r.method = "GET";
  r.path = "/api/items/9";
  EXPECT_EQ(body_of(make_router().dispatch(r)), json({{"id", "9"}}));
}

TEST(RouterTest, RejectsMalformedPatterns) {
  Router router;
  const Handler ok = [](const HttpRequest&) { return json_response(200, {}); };
  EXPECT_THROW(router.add("GET", "api/x", ok), std::invalid_argument);
  EXPECT_THROW(router.add("GET", "/api/{}", ok), std::invalid_argument);
  EXPECT_THROW(router.add("GET", "/api/{id", ok), std::invalid_argument);
  EXPECT_THROW(router.add("GET", "/api/{a}{b}", ok), std::invalid_argument);
  EXPECT_THROW(router.add("", "/api/x", ok), std::invalid_argument);
  EXPECT_THROW(router.add("GET", "/api/x", Handler{}), std::invalid_argument);
  EXPECT_NO_THROW(router.add("GET", "/api/{id}/x", ok));
}

// ---- a synchronous client with a timeout on every operation ---------------------------

struct Reply {
  error_code ec;
  http::response<http::string_body> res;
  json body() const { return json::parse(res.body()); }
  std::string header(http::field f) const { return std::string(res[f]); }
};

class Client {
 public:
  explicit Client(std::uint16_t port) : stream_(io_) {
    const tcp::endpoint endpoint(asio::ip::make_address("127.0.0.1"), port);
    connect_ec = run([&](auto handler) { stream_.async_connect(endpoint, handler); });
  }

  error_code write_raw(const std::string& bytes) {
    return run([&](auto handler) { asio::async_write(stream_, asio::buffer(bytes), handler); });
  }

  Reply read() {
    Reply reply;
    reply.ec = run([&](auto handler) { http::async_read(stream_, buffer_, reply.res, handler); });
    return reply;
  }

  Reply send(http::verb verb, const std::string& target, const std::string& body = "",
             const std::vector<std::pair<std::string, std::string>>& headers = {}) {
    http::request<http::string_body> req{verb, target, 11};
    req.set(http::field::host, "127.0.0.1");
    for (const auto& [name, value] : headers) req.set(name, value);
    req.body() = body;
    req.prepare_payload();
    Reply reply;
    reply.ec = run([&](auto handler) { http::async_write(stream_, req, handler); });
    return reply.ec ? reply : read();
  }

  Reply get(const std::string& target) { return send(http::verb::get, target); }

  error_code connect_ec;

 private:
  template <class Start>
  error_code run(Start start) {
    error_code result = asio::error::would_block;
    stream_.expires_after(kHangGuard);
    start([&result](error_code ec, auto&&...) { result = ec; });
    io_.restart();
    io_.run();
    return result;
  }

  asio::io_context io_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
};

bool closed_by_server(const error_code& ec) {
  return ec == http::error::end_of_stream || ec == asio::error::connection_reset ||
         ec == asio::error::eof;
}

// ---- a server on loopback -------------------------------------------------------------

class HttpServerTest : public ::testing::Test {
 protected:
  void start(HttpLimits limits = {}) {
    server_.emplace(io_, tcp::endpoint(asio::ip::make_address("127.0.0.1"), 0), make_router(),
                    limits);
    server_->start();
    std::promise<void> done;
    done_ = done.get_future();
    thread_ = std::thread([this, done = std::move(done)]() mutable {
      try {
        io_.run();
        done.set_value();
      } catch (...) {
        done.set_exception(std::current_exception());
      }
    });
  }

  void TearDown() override { stop_and_join(); }

  // Stops the server on its thread; run() must then return by itself.
  void stop_and_join() {
    if (!thread_.joinable()) return;
    asio::post(io_, [this] { server_->stop(); });
    const bool returned = done_.wait_for(kHangGuard) == std::future_status::ready;
    if (!returned) io_.stop();
    thread_.join();
    ASSERT_TRUE(returned) << "io_context::run() did not return after stop()";
    EXPECT_NO_THROW(done_.get());
  }

  template <class F>
  auto on_io_thread(F f) {
    auto task = std::make_shared<std::packaged_task<decltype(f())()>>(std::move(f));
    auto result = task->get_future();
    asio::post(io_, [task] { (*task)(); });
    if (result.wait_for(kHangGuard) != std::future_status::ready)
      throw std::runtime_error("io thread did not run the task");
    return result.get();
  }

  // Polls until the server has `n` open sessions; the deadline is a hang guard only.
  bool wait_for_open_sessions(std::size_t n) {
    const auto deadline = std::chrono::steady_clock::now() + kHangGuard;
    while (on_io_thread([this] { return server_->open_sessions(); }) != n) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(5ms);
    }
    return true;
  }

  void expect_still_serving() {
    Client client(port());
    const Reply r = client.get("/api/ping");
    ASSERT_FALSE(r.ec) << r.ec.message();
    EXPECT_EQ(r.res.result_int(), 200u);
  }

  std::uint16_t port() const { return server_->port(); }

  asio::io_context io_;
  std::optional<HttpServer> server_;
  std::future<void> done_;
  std::thread thread_;
};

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

TEST_F(HttpServerTest, ConnectionsAboveTheCapAreClosed) {
  HttpLimits limits;
  limits.max_connections = 2;
  start(limits);
  std::optional<Client> first(port());
  Client second(port());
  ASSERT_EQ(first->get("/api/ping").res.result_int(), 200u);  // both sessions now exist
  ASSERT_EQ(second.get("/api/ping").res.result_int(), 200u);
  Client third(port());
  const Reply refused = third.get("/api/ping");
  EXPECT_TRUE(closed_by_server(refused.ec)) << refused.ec.message();
  first.reset();  // frees a slot once the server sees the close
  ASSERT_TRUE(wait_for_open_sessions(1));
  expect_still_serving();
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
  EXPECT_THROW(HttpServer(other, taken, make_router()), boost::system::system_error);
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
}

}  // namespace
}  // namespace testbed::server
