// Tests server/http_server.* and server/http_session.*: the Router on its own, then a real
// HttpServer on loopback (its io_context on a background thread) driven by a small Beast
// client: whole, async and streamed replies.
#include "server/http_server.h"

#include <gtest/gtest.h>

#include <atomic>
#include <boost/asio/post.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <condition_variable>
#include <future>
#include <mutex>
#include <optional>
#include <set>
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
  router.add("PATCH", "/api/robots/{id}", [](const HttpRequest& r) {
    return json_response(200, {{"id", r.params.at("id")}, {"patch", json::parse(r.body)}});
  });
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

TEST(RouterTest, PatchIsRoutedAndListedInAllow) {
  const Router router = make_router();
  HttpRequest r = request("PATCH", "/api/robots/4");
  r.body = R"({"name": "r4"})";
  EXPECT_EQ(body_of(router.dispatch(r)), json({{"id", "4"}, {"patch", {{"name", "r4"}}}}));
  HttpRequest get = request("GET", "/api/robots/4");
  const HttpResponse wrong = router.dispatch(get);
  EXPECT_EQ(wrong.status, 405);
  EXPECT_EQ(wrong.headers.at(0).second, "PATCH");
}

// Collects what dispatch_async replies.
struct Replies {
  std::vector<HttpResponse> got;
  HttpReply reply() {
    return [this](HttpResponse r) { got.push_back(std::move(r)); };
  }
};

TEST(RouterAsyncTest, DispatchAsyncAnswersSyncRoutesAndRoutingErrorsAtOnce) {
  const Router router = make_router();
  Replies replies;
  router.dispatch_async(request("GET", "/api/items/5"), replies.reply());
  router.dispatch_async(request("GET", "/nowhere"), replies.reply());
  router.dispatch_async(request("GET", "/api/throw"), replies.reply());
  ASSERT_EQ(replies.got.size(), 3u);
  EXPECT_EQ(body_of(replies.got[0]), json({{"id", "5"}}));
  EXPECT_EQ(replies.got[1].status, 404);
  EXPECT_EQ(body_of(replies.got[2]), json({{"error", "boom"}}));
}

TEST(RouterAsyncTest, AsyncHandlerGetsParamsAndItsSecondReplyIsIgnored) {
  Router router;
  HttpReply kept;
  router.add_async("GET", "/a/{id}", [&kept](HttpRequest r, HttpReply reply) {
    kept = reply;  // a copy shares the guard
    reply(json_response(200, {{"id", r.params.at("id")}}));
    reply(json_response(200, {{"again", true}}));
  });
  Replies replies;
  router.dispatch_async(request("GET", "/a/x"), replies.reply());
  kept(json_response(200, {{"later", true}}));
  ASSERT_EQ(replies.got.size(), 1u);
  EXPECT_EQ(body_of(replies.got[0]), json({{"id", "x"}}));
}

TEST(RouterAsyncTest, AsyncHandlerExceptionIs500UnlessItHadReplied) {
  Router router;
  router.add_async("GET", "/throw",
                   [](HttpRequest, HttpReply) { throw std::runtime_error("async boom"); });
  router.add_async("GET", "/reply-then-throw", [](HttpRequest, HttpReply reply) {
    reply(json_response(201, {}));
    throw std::runtime_error("late");
  });
  Replies replies;
  router.dispatch_async(request("GET", "/throw"), replies.reply());
  router.dispatch_async(request("GET", "/reply-then-throw"), replies.reply());
  ASSERT_EQ(replies.got.size(), 2u);
  EXPECT_EQ(replies.got[0].status, 500);
  EXPECT_EQ(body_of(replies.got[0]), json({{"error", "async boom"}}));
  EXPECT_EQ(replies.got[1].status, 201);
}

TEST(RouterAsyncTest, SyncDispatchOfAnAsyncRouteIs500) {
  Router router;
  router.add_async("GET", "/a",
                   [](HttpRequest, HttpReply reply) { reply(json_response(200, {})); });
  HttpRequest r = request("GET", "/a");
  const HttpResponse response = router.dispatch(r);
  EXPECT_EQ(response.status, 500);
  EXPECT_NE(body_of(response)["error"].get<std::string>().find("dispatch_async"),
            std::string::npos);
  EXPECT_THROW(router.add_async("GET", "/b", AsyncHandler{}), std::invalid_argument);
  EXPECT_THROW(router.add_async("GET", "b", [](HttpRequest, HttpReply) {}), std::invalid_argument);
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

  // Reads exactly n bytes, whatever they are.
  error_code read_bytes(std::size_t n) {
    std::string bytes(n, '\0');
    return run([&](auto handler) { asio::async_read(stream_, asio::buffer(bytes), handler); });
  }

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

// The n-th byte of a generated body: a period coprime with the piece size, so a lost,
// repeated or reordered piece shows.
char byte_at(std::size_t i) { return static_cast<char>(i % 251); }

std::string generated(std::size_t size) {
  std::string bytes(size, '\0');
  for (std::size_t i = 0; i < size; ++i) bytes[i] = byte_at(i);
  return bytes;
}

std::size_t query_number(const HttpRequest& r, const std::string& key, std::size_t otherwise) {
  const auto it = r.query.find(key);
  return it == r.query.end() ? otherwise : std::stoull(it->second);
}

class HttpServerTest : public ::testing::Test {
 protected:
  // With `with_workers`, generators run on a pool of two threads.
  void start(HttpLimits limits = {}, bool with_workers = false) {
    Router router = make_router();
    add_fixture_routes(router);
    if (with_workers) workers_.emplace(2);
    server_.emplace(io_, tcp::endpoint(asio::ip::make_address("127.0.0.1"), 0), router, limits,
                    workers_ ? &*workers_ : nullptr);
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

  // The pools post back to io_, so they are joined after run() returned, before io_ goes.
  void TearDown() override {
    stop_and_join();
    replier_.join();
    if (workers_) workers_->join();
  }

  // GET /api/async/{id}: replies from the replier thread. GET /api/held: keeps the reply
  // for the test. GET /api/async-throw: throws before replying. GET /api/stream?size=&
  // chunk=&throw_at=: a generated body in pieces; its second call yields an empty piece and
  // its call number throw_at (1-based) throws.
  void add_fixture_routes(Router& router) {
    router.add_async("GET", "/api/async/{id}", [this](HttpRequest r, HttpReply reply) {
      asio::post(replier_, [id = r.params.at("id"), reply] {
        reply(json_response(200, {{"id", id}}));
      });
    });
    router.add_async("GET", "/api/held", [this](HttpRequest, HttpReply reply) {
      const std::lock_guard lock(mutex_);
      held_ = std::move(reply);
      changed_.notify_all();
    });
    router.add_async("GET", "/api/async-throw",
                     [](HttpRequest, HttpReply) { throw std::runtime_error("async boom"); });
    router.add("GET", "/api/stream", [this](const HttpRequest& r) {
      HttpResponse response;
      response.content_type = "application/octet-stream";
      response.stream = generator(query_number(r, "size", 0), query_number(r, "chunk", 64 << 10),
                                  query_number(r, "throw_at", 0));
      return response;
    });
  }

  std::function<bool(std::string&)> generator(std::size_t size, std::size_t chunk,
                                              std::size_t throw_at) {
    return [this, size, chunk, throw_at, offset = std::size_t{0}, calls = std::size_t{0},
            token = token_](std::string& out) mutable {
      ++calls;
      ++generator_calls_;
      {
        const std::lock_guard lock(mutex_);
        generator_threads_.insert(std::this_thread::get_id());
      }
      if (calls == throw_at) throw std::runtime_error("generator failed");
      if (calls == 2) return true;  // an empty piece is allowed
      const std::size_t n = std::min(chunk, size - offset);
      for (std::size_t i = offset; i < offset + n; ++i) out += byte_at(i);
      offset += n;
      return offset < size;  // the last call still delivers its piece
    };
  }

  // Waits for the next reply kept by GET /api/held.
  HttpReply take_held() {
    std::unique_lock lock(mutex_);
    if (!changed_.wait_for(lock, kHangGuard, [this] { return bool(held_); }))
      throw std::runtime_error("the held route was not called");
    return std::exchange(held_, nullptr);
  }

  std::set<std::thread::id> generator_threads() {
    const std::lock_guard lock(mutex_);
    return generator_threads_;
  }

  // Polls `done` on the test thread; the deadline is a hang guard only.
  template <class Predicate>
  static bool eventually(Predicate done) {
    const auto deadline = std::chrono::steady_clock::now() + kHangGuard;
    while (!done()) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(5ms);
    }
    return true;
  }

  // Every generator holds a copy of token_: one owner left means all were destroyed.
  bool generators_released() const { return token_.use_count() == 1; }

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
    const auto open = [this] { return server_->open_sessions(); };
    return eventually([&] { return on_io_thread(open) == n; });
  }

  void expect_still_serving() {
    Client client(port());
    const Reply r = client.get("/api/ping");
    ASSERT_FALSE(r.ec) << r.ec.message();
    EXPECT_EQ(r.res.result_int(), 200u);
  }

  std::uint16_t port() const { return server_->port(); }

  asio::io_context io_;
  std::optional<asio::thread_pool> workers_;
  asio::thread_pool replier_{1};  // where /api/async replies come from
  std::optional<HttpServer> server_;
  std::future<void> done_;
  std::thread thread_;

  std::mutex mutex_;  // guards held_ and generator_threads_
  std::condition_variable changed_;
  HttpReply held_;
  std::set<std::thread::id> generator_threads_;
  std::atomic<std::size_t> generator_calls_{0};
  const std::shared_ptr<int> token_ = std::make_shared<int>(0);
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
