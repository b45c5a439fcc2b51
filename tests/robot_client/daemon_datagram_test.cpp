// Tests what robot_client/daemon.* does with datagrams a peer controls (docs/reliability.md,
// "Limits"): a datagram from any address but the server's, one from the server's address
// that does not decode (oversized, truncated, garbage), and one whose sender is not the
// server are dropped and counted in counters().rejected (or, when the signed flag happens
// to be set, in auth_counts() as no_key: this daemon has no key); the daemon goes on (a
// WELCOME sent after them is taken). A daemon refused (name in use) backs off and keeps
// trying (issue 12 item 15); every HELLO carries the daemon's secret, the same one for the
// process's life (item 6). The test plays the server on its own socket.
#include <gtest/gtest.h>

#include <array>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>
#include <vector>

#include "control/robot_params.h"
#include "protocol/clock.h"
#include "protocol/messages.h"
#include "robot_client/daemon.h"
#include "robot_client/drive.h"
#include "robot_client/sim_drive.h"
#include "tests/protocol/datagram_util.h"

namespace testbed::robot {
namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace std::chrono_literals;

constexpr auto kHangGuard = 10s;  // only there so a broken daemon cannot hang ctest
using Bytes = std::vector<std::uint8_t>;

Bytes encoded(const protocol::Message& m, std::uint32_t sender, std::uint32_t seq) {
  return protocol::datagram_of(m, sender, seq);
}

class DaemonDatagrams : public ::testing::Test {
 protected:
  DaemonDatagrams()
      : server_(io_, udp::endpoint(asio::ip::make_address("127.0.0.1"), 0)),
        stranger_(io_, udp::endpoint(asio::ip::make_address("127.0.0.1"), 0)) {
    const control::RobotParams params = *control::builtin_robot("agent1");
    DaemonConfig cfg;
    cfg.name = "a1";
    cfg.server = server_.local_endpoint();
    cfg.defaults = {params, 100, 50};
    cfg.verbose = false;
    daemon_ = std::make_unique<RobotDaemon>(
        io_, cfg, std::make_unique<SimDrive>(SimSetup{params, {}, std::nullopt}));
  }
  ~DaemonDatagrams() override { daemon_->stop(); }

  template <class Predicate>
  void run_until(Predicate done) {
    const auto deadline = std::chrono::steady_clock::now() + kHangGuard;
    while (!done() && std::chrono::steady_clock::now() < deadline) io_.run_one_for(10ms);
    ASSERT_TRUE(done());
  }
  // Starts the daemon and returns where it sends from (its first HELLO's source).
  udp::endpoint start_and_hear_hello() {
    daemon_->start();
    udp::endpoint from;
    bool heard = false;
    server_.async_receive_from(asio::buffer(rx_), from,
                               [&](boost::system::error_code ec, std::size_t) { heard = !ec; });
    run_until([&] { return heard; });
    return from;
  }

  asio::io_context io_;
  udp::socket server_, stranger_;
  std::array<std::uint8_t, 2048> rx_{};
  std::unique_ptr<RobotDaemon> daemon_;
};

TEST_F(DaemonDatagrams, BadDatagramsAreCountedAndTheDaemonGoesOn) {
  const udp::endpoint daemon = start_and_hear_hello();
  const Bytes welcome =
      encoded(protocol::Welcome{4, protocol::WelcomeStatus::kOk}, protocol::kServerId, 1);
  std::vector<Bytes> bad;
  bad.push_back(Bytes(protocol::kMaxDatagram + 1, 0x46));       // over the maximum
  bad.push_back(Bytes(60000, 0));                               // over the receive buffer
  bad.push_back(Bytes(welcome.begin(), welcome.begin() + 10));  // a truncated header
  bad.push_back(Bytes{});
  bad.push_back(
      encoded(protocol::Welcome{4, protocol::WelcomeStatus::kOk}, 9, 2));  // not the server
  std::mt19937 rng(6);  // seeded: the same garbage every run
  for (int i = 0; i < 20; ++i) {
    Bytes garbage(std::uniform_int_distribution<std::size_t>(1, 1500)(rng));
    for (auto& b : garbage) b = static_cast<std::uint8_t>(rng());
    bad.push_back(garbage);
  }
  for (const Bytes& d : bad) server_.send_to(asio::buffer(d), daemon);
  stranger_.send_to(asio::buffer(welcome), daemon);  // a valid WELCOME, from the wrong address
  const std::uint64_t sent = bad.size() + 1;
  run_until([&] { return daemon_->counters().datagrams_in.load() >= sent; });
  const std::uint64_t no_key = daemon_->auth_counts()[protocol::AuthResult::kNoKey];
  EXPECT_EQ(daemon_->counters().rejected.load() + no_key, sent);
  EXPECT_FALSE(daemon_->welcomed());

  server_.send_to(asio::buffer(welcome), daemon);
  run_until([&] { return daemon_->welcomed(); });
  EXPECT_EQ(daemon_->counters().rejected.load() + no_key, sent);
}

// Issue 12 item 15: refused for "name in use", the daemon said HELLO (and logged a line)
// every 100 ms, forever. Refused at once for 3 s of wall time it now says HELLO at 0, 0.2,
// 0.6 and 1.4 s and at about 3.0 s (before the fix: 30 times); welcomed, it is taken.
TEST_F(DaemonDatagrams, ARefusedDaemonBacksOffAndKeepsTrying) {
  daemon_->start();
  std::vector<protocol::Secret> secrets;
  udp::endpoint from;
  std::function<void()> serve = [&] {
    server_.async_receive_from(asio::buffer(rx_), from, [&](boost::system::error_code ec, std::size_t n) {
      if (ec) return;
      const protocol::Decoded d = protocol::decode({rx_.data(), n});
      if (const auto* h = d.ok() ? std::get_if<protocol::Hello>(&d.message) : nullptr) {
        secrets.push_back(h->secret);
        server_.send_to(asio::buffer(encoded(protocol::Welcome{0, protocol::WelcomeStatus::kNameInUse},
                                             protocol::kServerId, static_cast<std::uint32_t>(secrets.size()))),
                        from);
      }
      serve();
    });
  };
  serve();
  io_.run_for(3s);
  std::printf("HELLOs in 3 s, each refused: %zu\n", secrets.size());
  EXPECT_GE(secrets.size(), 3u);  // it keeps trying
  EXPECT_LE(secrets.size(), 8u);  // 4 or 5 expected; every 100 ms would be 30
  EXPECT_FALSE(daemon_->welcomed());
  ASSERT_FALSE(secrets.empty());
  EXPECT_NE(secrets[0], protocol::Secret{});  // drawn at random, not left zero
  for (const auto& s : secrets) EXPECT_EQ(s, secrets[0]);
  // Welcomed at its next HELLO (at most 5 s away).
  server_.cancel();
  server_.async_receive_from(asio::buffer(rx_), from, [&](boost::system::error_code ec, std::size_t) {
    if (!ec)
      server_.send_to(asio::buffer(encoded(protocol::Welcome{7, protocol::WelcomeStatus::kOk},
                                           protocol::kServerId, 100)),
                      from);
  });
  run_until([&] { return daemon_->welcomed(); });
}

TEST_F(DaemonDatagrams, TwoDaemonProcessesDrawDifferentSecrets) {
  // The secret of the first HELLO from a source other than `other`.
  const auto first_secret = [this](RobotDaemon& d, const udp::endpoint& other, udp::endpoint& from) {
    d.start();
    protocol::Secret secret{};
    bool heard = false;
    std::function<void()> listen = [&] {
      server_.async_receive_from(asio::buffer(rx_), from, [&](boost::system::error_code ec, std::size_t n) {
        if (ec) return;
        const protocol::Decoded dec = protocol::decode({rx_.data(), n});
        const auto* h = dec.ok() ? std::get_if<protocol::Hello>(&dec.message) : nullptr;
        if (h && from != other) return secret = h->secret, heard = true, void();
        listen();
      });
    };
    listen();
    const auto deadline = std::chrono::steady_clock::now() + kHangGuard;
    while (!heard && std::chrono::steady_clock::now() < deadline) io_.run_one_for(10ms);
    server_.cancel();
    d.stop();
    io_.restart();
    io_.poll();  // the cancelled handlers run while what they refer to is alive
    EXPECT_TRUE(heard);
    return secret;
  };
  udp::endpoint first_from, second_from;
  const protocol::Secret a = first_secret(*daemon_, udp::endpoint{}, first_from);
  const control::RobotParams params = *control::builtin_robot("agent1");
  DaemonConfig cfg;
  cfg.name = "a1";
  cfg.server = server_.local_endpoint();
  cfg.defaults = {params, 100, 50};
  cfg.verbose = false;
  RobotDaemon second(io_, cfg, std::make_unique<SimDrive>(SimSetup{params, {}, std::nullopt}));
  const protocol::Secret b = first_secret(second, first_from, second_from);
  EXPECT_NE(a, protocol::Secret{});
  EXPECT_NE(b, protocol::Secret{});
  EXPECT_NE(a, b);
}

}  // namespace
}  // namespace testbed::robot
