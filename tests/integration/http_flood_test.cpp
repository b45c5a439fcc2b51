// E-STOP under a slow-client flood (issue 12, item 5): hundreds of connections that send
// one header byte per second (and reconnect at once when closed) must not keep
// POST /api/estop or the API from being answered while an experiment runs.
#include <gtest/gtest.h>

#include <atomic>
#include <boost/asio/write.hpp>
#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>

#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;

const std::vector<std::string> kAgents = {"a1", "a2", "a3", "a4"};

// Slow clients on their own thread: `count` connections, each sending one byte of a
// request header that never ends every `every`; a connection the server closed is
// opened again at once (as an attacker would: reconnecting is free).
class SlowClients {
 public:
  SlowClients(unsigned short port, std::size_t count, std::chrono::milliseconds every)
      : port_(port), sockets_(count), every_(every), thread_([this] { run(); }) {}
  ~SlowClients() {
    stop_ = true;
    thread_.join();
  }
  // Rounds completed: every connection was sent one more byte (or reopened).
  int rounds() const { return rounds_; }
  std::uint64_t reopened() const { return reopened_; }  // connections the server had closed
  std::uint64_t open() const { return open_; }          // connected at the end of a round

 private:
  void run() {
    const std::string header = "GET /api/robots HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ";
    std::vector<std::size_t> sent(sockets_.size(), 0);
    while (!stop_) {
      const auto round_start = std::chrono::steady_clock::now();
      std::uint64_t open = 0;
      for (std::size_t i = 0; i < sockets_.size() && !stop_; ++i) {
        auto& s = sockets_[i];
        boost::system::error_code ec;
        if (s) {  // one more byte: the header, then padding that never ends the field
          const char byte = sent[i] < header.size() ? header[sent[i]] : 'a';
          s->non_blocking(true, ec);
          s->write_some(asio::buffer(&byte, 1), ec);
          // A close by the server shows as a reset, or as data (a 503) or EOF to read.
          char sink[512];
          std::size_t got = ec ? 0 : s->read_some(asio::buffer(sink), ec);
          if (!ec && got > 0) ec = asio::error::eof;  // answered: refused, start again
          if (ec == asio::error::would_block) ec = {};
          if (ec) {
            s.reset();
            ++reopened_;
          } else {
            ++sent[i];
            ++open;
            continue;
          }
        }
        s = std::make_unique<tcp::socket>(io_);
        s->connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port_), ec);
        if (ec) {
          s.reset();
          continue;
        }
        sent[i] = 0;
        const char byte = header[0];
        s->write_some(asio::buffer(&byte, 1), ec);
        if (!ec) sent[i] = 1, ++open;
      }
      open_ = open;
      ++rounds_;
      while (!stop_ && std::chrono::steady_clock::now() < round_start + every_)
        std::this_thread::sleep_for(10ms);
    }
  }

  asio::io_context io_;
  unsigned short port_;
  std::vector<std::unique_ptr<tcp::socket>> sockets_;
  std::chrono::milliseconds every_;
  std::atomic<bool> stop_{false};
  std::atomic<int> rounds_{0};
  std::atomic<std::uint64_t> reopened_{0}, open_{0};
  std::thread thread_;
};

json pentagon(double duration) {
  json j = load_json(source("scenarios/circle_pentagon.json"));
  j["control_rate"] = 100;
  j["log_rate"] = 50;
  j["duration"] = duration;
  return j;
}

// One request, or status 0 if the server closed the connection unanswered.
HttpResult try_http(unsigned short port, const std::string& method, const std::string& target,
                    const HttpHeaders& headers = {}) {
  try {
    return http(port, method, target, "", headers);
  } catch (const std::exception& e) {
    HttpResult r;
    r.text = e.what();
    return r;
  }
}

TEST(HttpFlood, EstopAndTheApiAnswerWhile300SlowClientsHoldConnections) {
  Testbed tb("http_flood");
  const std::string file = tb.write_scenario("pentagon.json", pentagon(600));
  tb.start_server({"--run", file});
  for (const auto& a : kAgents) tb.start_daemon(a);
  ASSERT_TRUE(
      eventually([&] { return tb.get("/api/experiments/1").body["status"] == "running"; }, 30s))
      << tb.server().err();

  // 300 slow clients, more than the 256-connection cap, each a byte per second; two
  // rounds so that every one has been accepted and is being held.
  SlowClients slow(tb.http_port(), 300, 1000ms);
  ASSERT_TRUE(eventually([&] { return slow.rounds() >= 3; }, 30s));

  // The API answers (no token needed for reads).
  const HttpResult robots = try_http(tb.http_port(), "GET", "/api/robots");
  EXPECT_EQ(robots.status, 200) << "GET /api/robots unanswered under the flood: " << robots.text;

  // E-STOP (open: no token) is answered, and every daemon reports estopped.
  const auto t0 = std::chrono::steady_clock::now();
  const HttpResult estop = try_http(tb.http_port(), "POST", "/api/estop");
  const auto answered = std::chrono::steady_clock::now();
  ASSERT_EQ(estop.status, 200) << "POST /api/estop unanswered under the flood: " << estop.text;
  EXPECT_EQ(estop.body["robots"], 4);
  std::chrono::steady_clock::time_point all_estopped{};
  EXPECT_TRUE(eventually(
      [&] {
        const HttpResult r = try_http(tb.http_port(), "GET", "/api/robots");
        if (r.status != 200) return false;
        for (const auto& a : kAgents) {
          const json rb = robot(r.body, a);
          if (rb.is_null() || rb["state"].is_null() || rb["state"]["mode"] != "estopped")
            return false;
        }
        all_estopped = std::chrono::steady_clock::now();
        return true;
      },
      20s))
      << "not every daemon reports estopped";
  const json e = try_http(tb.http_port(), "GET", "/api/experiments/1").body;
  EXPECT_EQ(e["status"], "stopped");
  EXPECT_EQ(e["stop_reason"], "estop");
  std::printf(
      "flood: %d rounds of 300 slow clients, %llu connections closed by the server and reopened, "
      "%llu open; POST /api/estop answered in %.1f ms, all 4 estopped (as the API shows) "
      "%.1f ms after the POST\n",
      slow.rounds(), static_cast<unsigned long long>(slow.reopened()),
      static_cast<unsigned long long>(slow.open()),
      std::chrono::duration<double, std::milli>(answered - t0).count(),
      std::chrono::duration<double, std::milli>(all_estopped - t0).count());
}

}  // namespace
}  // namespace testbed::it
