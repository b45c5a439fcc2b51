// Shared by the tests of server/http_server.* and server/http_session.*
// (http_router_test.cpp, http_server_test.cpp, http_stream_test.cpp): the test Router, a
// small synchronous Beast client with a timeout on every operation, and the HttpServerTest
// fixture (a real HttpServer on loopback, its io_context on a background thread).
// Everything is inline so each test executable compiles its own copy.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <boost/asio/post.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "server/http_server.h"

namespace testbed::server::test {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using beast::error_code;
using nlohmann::json;
using namespace std::chrono_literals;

// Generous: only there so a broken server cannot hang ctest.
inline constexpr auto kHangGuard = 10s;

inline HttpResponse echo(const HttpRequest& request) {
  json body = json::parse(request.body, nullptr, false);
  if (body.is_discarded()) return json_error(400, "body is not JSON");
  return json_response(200, body);
}

inline Router make_router() {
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

inline HttpRequest request(const std::string& method, const std::string& target) {
  HttpRequest r;
  r.method = method;
  r.target = target;
  return r;
}

inline json body_of(const HttpResponse& response) { return json::parse(response.body); }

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

inline bool closed_by_server(const error_code& ec) {
  return ec == http::error::end_of_stream || ec == asio::error::connection_reset ||
         ec == asio::error::eof;
}

// ---- a server on loopback -------------------------------------------------------------

// The n-th byte of a generated body: a period coprime with the piece size, so a lost,
// repeated or reordered piece shows.
inline char byte_at(std::size_t i) { return static_cast<char>(i % 251); }

inline std::string generated(std::size_t size) {
  std::string bytes(size, '\0');
  for (std::size_t i = 0; i < size; ++i) bytes[i] = byte_at(i);
  return bytes;
}

inline std::size_t query_number(const HttpRequest& r, const std::string& key,
                                std::size_t otherwise) {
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
  // for the test. POST /api/estop: 200 (the HttpLimits::reserved_for default). GET
  // /api/async-throw: throws before replying. GET /api/stream?size=&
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
    router.add("POST", "/api/estop", [](const HttpRequest&) {
      return json_response(200, {{"estop", true}});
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

}  // namespace testbed::server::test
