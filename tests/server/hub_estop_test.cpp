// E-STOP without HTTP at the hub (server/controller_estop.cpp): an ESTOP from an operator's tool
// (sender kOperatorId, an endpoint the hub does not know) E-STOPs every daemon, and the
// tool gets ESTOP_REPORTs: one at once, one when every daemon has ACKed (or given up).
#include <gtest/gtest.h>

#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "protocol/messages.h"
#include "server/hub.h"
#include "tests/protocol/datagram_util.h"

namespace testbed::server {
namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace std::chrono_literals;
using Bytes = std::vector<std::uint8_t>;

class HubEstop : public ::testing::Test {
 protected:
  using Peer = protocol::UdpPeer;  // a daemon, or an operator's tool

  void SetUp() override {
    hub_.emplace(io_, HubConfig{.udp = {asio::ip::make_address("127.0.0.1"), 0}, .verbose = false});
    hub_->start();
  }
  Peer& peer() { return *peers_.emplace_back(std::make_unique<Peer>(io_)); }
  void send(Peer& p, const protocol::Message& m, std::uint32_t sender, std::uint32_t seq) {
    p.send(m, sender, seq, udp::endpoint(asio::ip::make_address("127.0.0.1"), hub_->udp_port()));
  }
  template <class Predicate>
  bool run_until(Predicate done) {
    return protocol::run_until(io_, done);
  }
  template <class M>
  std::vector<std::pair<protocol::Header, M>> all(const Peer& p) const {
    return p.all<M>();
  }
  Peer& robot(const std::string& name) {
    Peer& p = peer();
    protocol::Hello h;
    h.name = protocol::Name(name);
    h.params = {27, 1.42, 18.0, 9.47, 0.23, 0.101, 0};
    h.control_rate = 100;
    h.report_rate = 50;
    send(p, h, 0, 1);
    EXPECT_TRUE(run_until([&] { return !all<protocol::Welcome>(p).empty(); }));
    p.id = all<protocol::Welcome>(p).front().second.robot_id;
    return p;
  }
  // ACKs every ESTOP the robot has received so far.
  void ack_estops(Peer& r) {
    for (const auto& [h, m] : all<protocol::Estop>(r))
      send(r, protocol::Ack{protocol::MsgType::kEstop, h.seq, protocol::AckStatus::kOk}, r.id,
           100 + h.seq);
  }

  asio::io_context io_;
  std::optional<Hub> hub_;
  std::vector<std::unique_ptr<Peer>> peers_;
};

TEST_F(HubEstop, AnOperatorsEstopStopsEveryDaemonAndIsReportedOnceAllAcked) {
  Peer& a = robot("a1");
  Peer& b = robot("a2");
  Peer& tool = peer();
  send(tool, protocol::Estop{}, protocol::kOperatorId, 7);
  ASSERT_TRUE(run_until([&] {
    return !all<protocol::Estop>(a).empty() && !all<protocol::Estop>(b).empty();
  })) << "the daemons were not sent ESTOP";
  ASSERT_TRUE(run_until([&] { return !all<protocol::EstopReport>(tool).empty(); }));
  const protocol::EstopReport first = all<protocol::EstopReport>(tool).front().second;
  EXPECT_EQ(first.acked_seq, 7u);
  EXPECT_EQ(first.robots, 2u);
  EXPECT_EQ(first.done, 0);
  ack_estops(a);
  ack_estops(b);
  ASSERT_TRUE(run_until([&] {
    const auto reports = all<protocol::EstopReport>(tool);
    return !reports.empty() && reports.back().second.done == 1;
  }));
  const protocol::EstopReport last = all<protocol::EstopReport>(tool).back().second;
  EXPECT_EQ(last.robots, 2u);
  EXPECT_EQ(last.acked, 2u);
  EXPECT_EQ(last.acked_seq, 7u);
  // A resend of the request (its report lost) is answered again, without a new round.
  const std::size_t estops_before = all<protocol::Estop>(a).size();
  send(tool, protocol::Estop{}, protocol::kOperatorId, 8);
  const std::size_t reports = all<protocol::EstopReport>(tool).size();
  ASSERT_TRUE(run_until([&] { return all<protocol::EstopReport>(tool).size() > reports; }));
  EXPECT_EQ(all<protocol::EstopReport>(tool).back().second.done, 1);
  io_.run_for(150ms);  // a new round would resend ESTOP within 100 ms
  EXPECT_EQ(all<protocol::Estop>(a).size(), estops_before);
  EXPECT_EQ(hub_->rejected_datagrams(), 0u);
}

TEST_F(HubEstop, WithNoDaemonsTheReportIsFinalAtOnce) {
  Peer& tool = peer();
  send(tool, protocol::Estop{}, protocol::kOperatorId, 1);
  ASSERT_TRUE(run_until([&] { return !all<protocol::EstopReport>(tool).empty(); }));
  const protocol::EstopReport r = all<protocol::EstopReport>(tool).front().second;
  EXPECT_EQ(r.done, 1);
  EXPECT_EQ(r.robots, 0u);
}

TEST_F(HubEstop, AnEstopFromAnUnknownSenderThatIsNotTheOperatorIsRejected) {
  Peer& a = robot("a1");
  Peer& stranger = peer();
  send(stranger, protocol::Estop{}, 12345, 1);
  io_.run_for(200ms);
  EXPECT_TRUE(all<protocol::Estop>(a).empty());
  EXPECT_TRUE(all<protocol::EstopReport>(stranger).empty());
  EXPECT_EQ(hub_->rejected_datagrams(), 1u);
}

}  // namespace
}  // namespace testbed::server
