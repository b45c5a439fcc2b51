// An ESTOP straight from an operator's tool (testbed-estop --robot; robot_client/daemon.*):
// the daemon takes an ESTOP, and only an ESTOP, from a sender other than its server when
// the header's sender is protocol::kOperatorId; it ACKs it to that sender and stops
// (zero torque, mode estopped). With a key, only a signed one counts.
#include <gtest/gtest.h>

#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <memory>
#include <optional>
#include <vector>

#include "control/robot_params.h"
#include "protocol/auth.h"
#include "protocol/messages.h"
#include "robot_client/daemon.h"
#include "robot_client/sim_drive.h"
#include "tests/protocol/datagram_util.h"

namespace testbed::robot {
namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace std::chrono_literals;
using Bytes = std::vector<std::uint8_t>;

protocol::AuthKey lab_key() { return {std::vector<std::uint8_t>(32, 0x5a)}; }

Bytes sign(Bytes d) {
  const protocol::DatagramSigner signer(lab_key());
  const std::size_t len = d.size();
  d.resize(protocol::kMaxDatagram);
  const std::size_t n = signer.sign(d, len, protocol::wall_ns());
  d.resize(n);
  return d;
}

using Peer = protocol::UdpPeer;  // the server, or an operator's tool

class DaemonOperatorEstop : public ::testing::Test {
 protected:
  void make_daemon(bool keyed) {
    const control::RobotParams params = *control::builtin_robot("agent1");
    DaemonConfig cfg;
    cfg.name = "a1";
    cfg.server = server_.socket.local_endpoint();
    cfg.defaults = {params, 100, 50};
    cfg.verbose = false;
    if (keyed) cfg.key = lab_key();
    daemon_ = std::make_unique<RobotDaemon>(
        io_, cfg, std::make_unique<SimDrive>(SimSetup{params, {}, std::nullopt}));
    daemon_->start();
    at_ = udp::endpoint(asio::ip::make_address("127.0.0.1"), daemon_->port());
  }
  ~DaemonOperatorEstop() override {
    if (daemon_) daemon_->stop();
  }
  template <class Predicate>
  bool run_until(Predicate done) {
    return protocol::run_until(io_, done);
  }
  bool reports(protocol::Mode mode) {
    return run_until([&] {
      const auto states = server_.messages<protocol::State>();
      return !states.empty() && states.back().mode == mode;
    });
  }

  asio::io_context io_;
  Peer server_{io_}, tool_{io_};
  std::unique_ptr<RobotDaemon> daemon_;
  udp::endpoint at_;
};

TEST_F(DaemonOperatorEstop, AnEstopFromTheOperatorIsAckedToItAndStopsTheRobot) {
  make_daemon(false);
  ASSERT_TRUE(reports(protocol::Mode::kIdle));
  tool_.socket.send_to(
      asio::buffer(protocol::datagram_of(protocol::Estop{}, protocol::kOperatorId, 41)), at_);
  ASSERT_TRUE(run_until([&] { return !tool_.messages<protocol::Ack>().empty(); }))
      << "no ACK to the operator";
  const protocol::Ack ack = tool_.messages<protocol::Ack>().front();
  EXPECT_EQ(ack.acked_type, protocol::MsgType::kEstop);
  EXPECT_EQ(ack.acked_seq, 41u);
  EXPECT_EQ(ack.status, protocol::AckStatus::kOk);
  EXPECT_TRUE(reports(protocol::Mode::kEstopped));
  EXPECT_EQ(daemon_->counters().operator_estops.load(), 1u);
  EXPECT_TRUE(server_.messages<protocol::Ack>().empty()) << "the operator's ACK went to the server";
}

TEST_F(DaemonOperatorEstop, OnlyAnEstopIsTakenFromAnotherSender) {
  make_daemon(false);
  ASSERT_TRUE(reports(protocol::Mode::kIdle));
  const std::uint64_t before = daemon_->counters().datagrams_in.load();
  tool_.socket.send_to(
      asio::buffer(protocol::datagram_of(protocol::Stop{1}, protocol::kOperatorId, 1)), at_);
  tool_.socket.send_to(
      asio::buffer(protocol::datagram_of(protocol::Assign{}, protocol::kOperatorId, 2)), at_);
  // ESTOP claiming to be the server, from another address: not the operator's, not taken.
  tool_.socket.send_to(
      asio::buffer(protocol::datagram_of(protocol::Estop{}, protocol::kServerId, 3)), at_);
  ASSERT_TRUE(run_until([&] { return daemon_->counters().datagrams_in.load() >= before + 3; }));
  EXPECT_EQ(daemon_->counters().rejected.load(), 3u);
  io_.run_for(100ms);
  EXPECT_TRUE(tool_.messages<protocol::Ack>().empty());
  EXPECT_EQ(daemon_->counters().operator_estops.load(), 0u);
  EXPECT_TRUE(reports(protocol::Mode::kIdle));
}

TEST_F(DaemonOperatorEstop, WithAKeyOnlyASignedEstopCounts) {
  make_daemon(true);
  const Bytes unsigned_estop = protocol::datagram_of(protocol::Estop{}, protocol::kOperatorId, 5);
  tool_.socket.send_to(asio::buffer(unsigned_estop), at_);
  ASSERT_TRUE(
      run_until([&] { return daemon_->auth_counts()[protocol::AuthResult::kUnsigned] >= 1; }));
  EXPECT_EQ(daemon_->counters().operator_estops.load(), 0u);
  tool_.socket.send_to(
      asio::buffer(sign(protocol::datagram_of(protocol::Estop{}, protocol::kOperatorId, 6))), at_);
  ASSERT_TRUE(run_until([&] { return !tool_.messages<protocol::Ack>().empty(); }));
  EXPECT_EQ(tool_.messages<protocol::Ack>().front().acked_seq, 6u);
  EXPECT_EQ(daemon_->counters().operator_estops.load(), 1u);
}

}  // namespace
}  // namespace testbed::robot
