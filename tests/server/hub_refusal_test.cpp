// A daemon that refuses its ASSIGN (issue 12, item 7: the refusal was only in the daemon's
// log; the server said "waiting for robot daemons: a1"). A peer on loopback plays the
// daemon and refuses with a reason in its ACK: the hub records a `refused` event in the
// store although the experiment has not started, the event reaches the feed with the
// reason, the experiment's JSON shows it per agent, and starting answers 409 with it.
#include <gtest/gtest.h>

#include <array>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "db/store.h"
#include "db/writer.h"
#include "protocol/messages.h"
#include "server/hub.h"
#include "tests/db/store_test_util.h"
#include "tests/protocol/datagram_util.h"

namespace testbed::server {
namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using nlohmann::json;
using namespace std::chrono_literals;

constexpr auto kHangGuard = 10s;  // only there so a broken hub cannot hang ctest

const char* const kScenario = R"({
  "name": "refused", "duration": 10,
  "reference": {"type": "circle", "speed": 0.5, "turn_rate": 0.1},
  "agents": [{"id": "a1", "robot": "agent1", "leader": "reference", "start": [0, 0, 0]}]
})";

class HubRefusal : public ::testing::Test {
 protected:
  HubRefusal() : catalog_(db::Store::open(store_.path())), writer_(store_.path()) {
    hub_.emplace(io_, HubConfig{.udp = {asio::ip::make_address("127.0.0.1"), 0},
                                .verbose = false,
                                .store = &writer_,
                                .catalog = &catalog_});
    hub_->on_event([this](const json& e) { events_.push_back(e); });
    hub_->start();
    receive();
  }
  void receive() {
    socket_.async_receive_from(asio::buffer(rx_), from_,
                               [this](boost::system::error_code ec, std::size_t n) {
                                 if (ec) return;
                                 got_.push_back(protocol::decode({rx_.data(), n}));
                                 receive();
                               });
  }
  void send(const protocol::Message& m) {
    socket_.send_to(asio::buffer(protocol::datagram_of(m, robot_id_, ++seq_)),
                    udp::endpoint(asio::ip::make_address("127.0.0.1"), hub_->udp_port()));
  }
  template <class Predicate>
  void run_until(Predicate done) {
    const auto deadline = std::chrono::steady_clock::now() + kHangGuard;
    while (!done() && std::chrono::steady_clock::now() < deadline) io_.run_one_for(10ms);
    ASSERT_TRUE(done());
  }
  template <class M>
  std::optional<std::pair<protocol::Header, M>> first() const {
    for (const auto& d : got_)
      if (const auto* m = std::get_if<M>(&d.message)) return std::pair{d.header, *m};
    return std::nullopt;
  }

  db::test::TempStore store_;
  db::Store catalog_;
  db::Writer writer_;
  asio::io_context io_;
  std::optional<Hub> hub_;
  udp::socket socket_{io_, udp::endpoint(udp::v4(), 0)};
  std::array<std::uint8_t, 2048> rx_{};
  udp::endpoint from_;
  std::vector<protocol::Decoded> got_;
  std::vector<json> events_;
  std::uint32_t robot_id_ = 0, seq_ = 0;
};

TEST_F(HubRefusal, ARefusedAssignIsAStoredEventAndAnApiError) {
  protocol::Hello h;
  h.name = protocol::Name("a1");
  h.params = {27, 1.42, 18.0, 9.47, 0.23, 0.101, 0};
  h.control_rate = 100, h.report_rate = 50;
  send(h);
  run_until([&] { return first<protocol::Welcome>().has_value(); });
  robot_id_ = first<protocol::Welcome>()->second.robot_id;

  CommandResult created;  // without workers the catalog's insert runs at once
  hub_->create_experiment(kScenario, false, [&](const CommandResult& r) { created = r; });
  ASSERT_EQ(created.status, CommandStatus::kCreated) << created.body.dump();
  const int id = created.body["id"].get<int>();
  run_until([&] { return first<protocol::Assign>().has_value(); });
  const protocol::Header assign = first<protocol::Assign>()->first;
  send(protocol::Ack{protocol::MsgType::kAssign, assign.seq, protocol::AckStatus::kBadTimeouts});
  run_until([&] { return hub_->experiment(id).body["agents"][0]["refused"] == true; });

  const std::string why = "refused: hold_timeout or stop_timeout out of range";
  const json agent = hub_->experiment(id).body["agents"][0];
  EXPECT_EQ(agent.value("refusal", ""), why) << agent.dump();

  const CommandResult start = hub_->start_experiment(id);
  EXPECT_EQ(start.status, CommandStatus::kRefusedByDaemon);
  const std::string error = start.body["error"].get<std::string>();
  EXPECT_NE(error.find("a1"), std::string::npos) << error;
  EXPECT_NE(error.find(why), std::string::npos) << error;
  EXPECT_EQ(error.find("waiting for"), std::string::npos) << error;

  bool fed = false;
  for (const json& e : events_)
    if (e["kind"] == "refused") fed = e["agent"] == "a1" && e["detail"].value("reason", "") == why;
  EXPECT_TRUE(fed) << "no refused event with the reason on the feed";

  writer_.flush();
  std::optional<db::EventRecord> stored;
  for (const db::EventRecord& e : catalog_.events(id))
    if (e.kind == "refused") stored = e;
  ASSERT_TRUE(stored.has_value()) << "no refused event in the store";
  EXPECT_EQ(stored->agent, "a1");
  const json detail = json::parse(stored->detail);
  EXPECT_EQ(detail["reason"], why);
  EXPECT_EQ(detail["command"], "ASSIGN");
}

}  // namespace
}  // namespace testbed::server
