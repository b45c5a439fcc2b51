// Tests what robot_client/daemon.* does with datagrams a peer controls (docs/reliability.md,
// "Limits"): a datagram from any address but the server's, one from the server's address
// that does not decode (oversized, truncated, garbage), and one whose sender is not the
// server are dropped and counted in counters().rejected (or, when the signed flag happens
// to be set, in auth_counts() as no_key: this daemon has no key); the daemon goes on (a
// WELCOME sent after them is taken). The test plays the server on its own socket.
#include <gtest/gtest.h>

#include <array>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cstdint>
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

}  // namespace
}  // namespace testbed::robot
