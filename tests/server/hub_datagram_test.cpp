// Tests what server/hub.* does with datagrams a peer controls (docs/reliability.md,
// "Limits"): oversized, truncated, garbage, wrong version, a bad body, and valid datagrams
// from a sender that never said HELLO are dropped and counted in rejected_datagrams() (or,
// when the signed flag happens to be set, in auth_counts() as no_key: this hub has no
// key); the hub goes on serving (a HELLO sent after them is welcomed, a PING answered). Past
// max_robots, a new name is refused with WELCOME "full" and a known one still gets in.
// With a key, only signed, fresh, new datagrams reach the hub, and its replies are signed.
#include <gtest/gtest.h>

#include <array>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "protocol/auth.h"
#include "protocol/clock.h"
#include "protocol/messages.h"
#include "server/hub.h"
#include "tests/protocol/datagram_util.h"

namespace testbed::server {
namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace std::chrono_literals;

constexpr auto kHangGuard = 10s;  // only there so a broken hub cannot hang ctest
using Bytes = std::vector<std::uint8_t>;

Bytes encoded(const protocol::Message& m, std::uint32_t sender = 0, std::uint32_t seq = 1) {
  return protocol::datagram_of(m, sender, seq);
}

// `secret` stands for the daemon process (its 16 bytes all that value).
protocol::Hello hello(const std::string& name, std::uint8_t secret = 1) {
  protocol::Hello h;
  h.secret.fill(secret);
  h.name = protocol::Name(name);
  h.params = {27, 1.42, 18.0, 9.47, 0.23, 0.101, 0};
  h.control_rate = 100;
  h.report_rate = 50;
  return h;
}

class HubDatagrams : public ::testing::Test {
 protected:
  void make_hub(std::size_t max_robots = 256) {
    hub_.emplace(io_, HubConfig{.udp = {asio::ip::make_address("127.0.0.1"), 0},
                                .max_robots = max_robots,
                                .verbose = false});
    hub_->start();
  }
  udp::endpoint hub_endpoint() const {
    return {asio::ip::make_address("127.0.0.1"), hub_->udp_port()};
  }

  // A peer on its own socket; replies it receives are decoded into `got`.
  struct Peer {
    explicit Peer(asio::io_context& io) : socket(io, udp::endpoint(udp::v4(), 0)) {}
    udp::socket socket;
    std::array<std::uint8_t, 2048> rx{};
    udp::endpoint from;
    std::vector<protocol::Decoded> got;
    std::vector<Bytes> raw;  // as received
  };
  Peer& peer() {
    peers_.push_back(std::make_unique<Peer>(io_));
    Peer& p = *peers_.back();
    receive(p);
    return p;
  }
  void receive(Peer& p) {
    p.socket.async_receive_from(asio::buffer(p.rx), p.from,
                                [this, &p](boost::system::error_code ec, std::size_t n) {
                                  if (ec) return;
                                  p.got.push_back(protocol::decode({p.rx.data(), n}));
                                  p.raw.emplace_back(p.rx.begin(), p.rx.begin() + static_cast<std::ptrdiff_t>(n));
                                  receive(p);
                                });
  }
  void send(Peer& p, const Bytes& d) { p.socket.send_to(asio::buffer(d), hub_endpoint()); }
  template <class Predicate>
  void run_until(Predicate done) {
    const auto deadline = std::chrono::steady_clock::now() + kHangGuard;
    while (!done() && std::chrono::steady_clock::now() < deadline) io_.run_one_for(10ms);
    ASSERT_TRUE(done());
  }
  // The WELCOME the peer got (after `skip` earlier replies), once it has come.
  protocol::Welcome welcome(Peer& p, std::size_t skip = 0) {
    std::optional<protocol::Welcome> w;
    run_until([&] {
      for (std::size_t i = skip; i < p.got.size(); ++i)
        if (const auto* m = std::get_if<protocol::Welcome>(&p.got[i].message)) w = *m;
      return w.has_value();
    });
    return w.value_or(protocol::Welcome{});
  }

  asio::io_context io_;
  std::optional<Hub> hub_;
  std::vector<std::unique_ptr<Peer>> peers_;
};

TEST_F(HubDatagrams, EveryKindOfBadDatagramIsCountedAndTheHubGoesOnServing) {
  make_hub();
  Peer& p = peer();
  const Bytes ping = encoded(protocol::Ping{7}, 5);
  std::vector<Bytes> bad;
  bad.push_back(Bytes(protocol::kMaxDatagram + 1, 0x46));  // over the maximum
  bad.push_back(Bytes(60000, 0));  // over the receive buffer: cut, still too long
  bad.push_back(Bytes(ping.begin(), ping.begin() + 10));  // a truncated header
  bad.push_back(Bytes{});                                 // empty
  Bytes wrong_version = ping;
  wrong_version[2] = 1;  // the version before HELLO carried a secret
  bad.push_back(wrong_version);
  Bytes unknown_type = ping;
  unknown_type[3] = 99;
  bad.push_back(unknown_type);
  Bytes long_name = encoded(hello("a1"));
  long_name[protocol::kHeaderSize] = 200;  // name length above 32: a bad body
  bad.push_back(long_name);
  bad.push_back(ping);  // valid, but robot 5 never said HELLO
  std::mt19937 rng(6);  // seeded: the same garbage every run
  for (int i = 0; i < 20; ++i) {
    Bytes garbage(std::uniform_int_distribution<std::size_t>(1, 1500)(rng));
    for (auto& b : garbage) b = static_cast<std::uint8_t>(rng());
    bad.push_back(garbage);
  }
  for (const Bytes& d : bad) send(p, d);
  // Datagrams from one socket arrive in order on loopback: once the WELCOME is back,
  // every bad one before the HELLO has been handled.
  send(p, encoded(hello("a1")));
  const protocol::Welcome w = welcome(p);
  EXPECT_EQ(w.status, protocol::WelcomeStatus::kOk);
  EXPECT_EQ(hub_->rejected_datagrams() + hub_->auth_counts()[protocol::AuthResult::kNoKey],
            bad.size());
  EXPECT_TRUE(p.got.size() == 1) << "the hub answered a bad datagram";

  send(p, encoded(protocol::Ping{8}, w.robot_id, 2));
  run_until([&] { return p.got.size() == 2; });
  ASSERT_TRUE(std::holds_alternative<protocol::Pong>(p.got[1].message));
  EXPECT_EQ(std::get<protocol::Pong>(p.got[1].message).ping_id, 8u);
  ASSERT_EQ(hub_->robots().size(), 1u);
  EXPECT_EQ(hub_->robots()[0]["name"], "a1");
}

TEST_F(HubDatagrams, DatagramsOfAKnownRobotFromAnotherAddressAreRejected) {
  make_hub();
  Peer& robot = peer();
  send(robot, encoded(hello("a1")));
  const std::uint32_t id = welcome(robot).robot_id;
  Peer& spoofer = peer();
  send(robot, encoded(protocol::Ping{1}, id, 2));  // the robot is fresh: its name is in use
  send(spoofer, encoded(protocol::Ping{1}, id, 2));
  send(spoofer, encoded(hello("a1", 2)));  // another process: the name is in use
  EXPECT_EQ(welcome(spoofer).status, protocol::WelcomeStatus::kNameInUse);
  EXPECT_EQ(hub_->rejected_datagrams(), 1u);
}

// Issue 12 item 6. Another secret gets a held name only once the holder's socket is
// closed (the hub probes it); the holder's own secret gets it back from anywhere at once.
TEST_F(HubDatagrams, AnotherSecretTakesANameOnlyOnceItsHoldersSocketIsClosed) {
  make_hub();
  Peer& robot = peer();
  send(robot, encoded(hello("a1")));
  const std::uint32_t id = welcome(robot).robot_id;
  ASSERT_NE(id, 0u);
  Peer& restarted = peer();
  send(restarted, encoded(hello("a1", 3)));
  EXPECT_EQ(welcome(restarted).status, protocol::WelcomeStatus::kNameInUse);
  // The probe reached the holder: one empty datagram, which it would drop as malformed.
  run_until([&] {
    for (const Bytes& r : robot.raw)
      if (r.empty()) return true;
    return false;
  });
  // The same daemon from a new socket: taken at once, the same id.
  Peer& moved = peer();
  send(moved, encoded(hello("a1")));
  const protocol::Welcome w = welcome(moved);
  EXPECT_EQ(w.status, protocol::WelcomeStatus::kOk);
  EXPECT_EQ(w.robot_id, id);
  ASSERT_EQ(hub_->robots().size(), 1u);
  EXPECT_EQ(hub_->robots()[0]["endpoint"],
            "127.0.0.1:" + std::to_string(moved.socket.local_endpoint().port()));
  // Its socket closes (the process is gone): now a restarted daemon gets the name, the id.
  const std::size_t before = restarted.got.size();
  moved.socket.close();
  send(restarted, encoded(hello("a1", 3), 0, 2));
  const protocol::Welcome taken = welcome(restarted, before);
  EXPECT_EQ(taken.status, protocol::WelcomeStatus::kOk);
  EXPECT_EQ(taken.robot_id, id);
  EXPECT_EQ(hub_->robots()[0]["endpoint"],
            "127.0.0.1:" + std::to_string(restarted.socket.local_endpoint().port()));
}

TEST_F(HubDatagrams, PastMaxRobotsNewNamesAreRefusedAsFull) {
  make_hub(2);
  Peer& a = peer();
  Peer& b = peer();
  Peer& c = peer();
  send(a, encoded(hello("a1")));
  EXPECT_EQ(welcome(a).status, protocol::WelcomeStatus::kOk);
  send(b, encoded(hello("a2")));
  EXPECT_EQ(welcome(b).status, protocol::WelcomeStatus::kOk);
  send(c, encoded(hello("a3")));
  EXPECT_EQ(welcome(c).status, protocol::WelcomeStatus::kFull);
  send(a, encoded(hello("a1"), 0, 2));  // a known robot saying HELLO again still gets in
  EXPECT_EQ(welcome(a, 1).status, protocol::WelcomeStatus::kOk);
  EXPECT_EQ(hub_->robots().size(), 2u);
}

Bytes signed_with(const protocol::AuthKey& key, Bytes d, std::int64_t wall) {
  const std::size_t n = d.size();
  d.resize(protocol::kMaxDatagram);
  d.resize(protocol::DatagramSigner(key).sign(d, n, wall));
  return d;
}

TEST_F(HubDatagrams, WithAKeyOnlySignedFreshNewDatagramsReachTheHubAndItsRepliesAreSigned) {
  const protocol::AuthKey key{Bytes(32, 0x5a)}, other{Bytes(32, 0xa5)};
  const std::int64_t wall = 1'700'000'000'000'000'000;  // the hub's wall clock, fixed
  hub_.emplace(io_, HubConfig{.udp = {asio::ip::make_address("127.0.0.1"), 0},
                              .verbose = false,
                              .auth = {.key = key, .wall_clock = [wall] { return wall; }, .verbose = false}});
  hub_->start();
  Peer& p = peer();
  send(p, encoded(hello("a1")));                                          // unsigned
  send(p, signed_with(other, encoded(hello("a1")), wall));                // another key
  send(p, signed_with(key, encoded(hello("a1")), wall - 2'000'000'001));  // too old
  const Bytes good = signed_with(key, encoded(hello("a1")), wall);
  send(p, good);
  run_until([&] { return p.raw.size() == 1; });
  protocol::DatagramVerifier verifier(key);
  protocol::Verdict v = verifier.verify(p.raw[0], wall);
  ASSERT_EQ(v.result, protocol::AuthResult::kOk);
  const protocol::Decoded w = protocol::decode(std::span(p.raw[0]).first(v.payload_size));
  ASSERT_TRUE(std::holds_alternative<protocol::Welcome>(w.message));
  const std::uint32_t id = std::get<protocol::Welcome>(w.message).robot_id;

  send(p, good);  // the same bytes again: a replay, never a second WELCOME
  send(p, signed_with(key, encoded(protocol::Ping{3}, id, 2), wall));
  run_until([&] { return p.raw.size() == 2; });  // in order on loopback: the replay went first
  v = verifier.verify(p.raw[1], wall);
  ASSERT_EQ(v.result, protocol::AuthResult::kOk);
  EXPECT_TRUE(std::holds_alternative<protocol::Pong>(
      protocol::decode(std::span(p.raw[1]).first(v.payload_size)).message));

  const protocol::AuthCounts c = hub_->auth_counts();
  EXPECT_EQ(c[protocol::AuthResult::kOk], 2u);
  EXPECT_EQ(c[protocol::AuthResult::kUnsigned], 1u);
  EXPECT_EQ(c[protocol::AuthResult::kBadTag], 1u);
  EXPECT_EQ(c[protocol::AuthResult::kStale], 1u);
  EXPECT_EQ(c[protocol::AuthResult::kReplayed], 1u);
  EXPECT_EQ(hub_->rejected_datagrams(), 0u);
  const nlohmann::json report = hub_->udp_report();
  EXPECT_EQ(report["key"], true);
  EXPECT_EQ(report["auth"]["replayed"], 1);
  EXPECT_EQ(hub_->robots().size(), 1u);
}

}  // namespace
}  // namespace testbed::server
