// The experiment core (server/experiment_controller.h) on a fake clock, keeping what its
// handlers return (the datagrams and events to emit) and a Recorder that keeps what is
// recorded. Fake daemons are endpoints the test speaks for: it feeds their datagrams in and
// reads what the core sent them. Nothing here sleeps, binds a socket or reads a clock.
#pragma once

#include <gtest/gtest.h>

#include <boost/asio/ip/udp.hpp>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "protocol/messages.h"
#include "server/experiment_controller.h"
#include "tests/protocol/datagram_util.h"

namespace testbed::server::test {

using boost::asio::ip::udp;
using nlohmann::json;

constexpr std::int64_t kMs = 1'000'000;  // [ns]
constexpr std::int64_t kS = 1'000 * kMs;

// Every datagram the core's handlers returned, in order.
struct SentLog {
  // The messages of type M sent to `to` (in order), with their seqs.
  template <class M>
  std::vector<std::pair<std::uint32_t, M>> to(const udp::endpoint& to) const {
    std::vector<std::pair<std::uint32_t, M>> out;
    for (const Outgoing& s : sent)
      if (const auto* m = std::get_if<M>(&s.msg); m && s.to == to) out.emplace_back(s.seq, *m);
    return out;
  }
  std::vector<Outgoing> sent;
};

class FakeRecorder final : public Recorder {
 public:
  void record(db::Record r) override { records.push_back(std::move(r)); }
  std::optional<db::StoreHealth> health() const override { return store; }
  template <class R>
  std::vector<R> of() const {
    std::vector<R> out;
    for (const auto& r : records)
      if (const auto* x = std::get_if<R>(&r)) out.push_back(*x);
    return out;
  }
  std::vector<db::Record> records;
  std::optional<db::StoreHealth> store = db::StoreHealth{};
};

struct Daemon {
  std::string name;
  udp::endpoint endpoint;
  protocol::Secret secret{};
  std::uint32_t id = 0;  // from its WELCOME
  std::uint32_t seq = 0;
};

// Two agents by default: a1 follows the reference, a2 follows a1 at 0.5 m behind.
inline std::string two_agents(const std::string& leader_loss = "stop", double duration = 2) {
  return R"({"name": "core", "duration": )" + std::to_string(duration) + R"(, "leader_loss": ")" +
         leader_loss + R"(",
    "reference": {"type": "circle", "speed": 0.5, "turn_rate": 0.1},
    "agents": [
      {"id": "a1", "robot": "agent1", "leader": "reference", "start": [0, 0, 0]},
      {"id": "a2", "robot": "agent2", "leader": "a1", "offset": [0.5, 0], "start": [-0.5, 0, 0]}]})";
}

class Core : public ::testing::Test {
 protected:
  Core() : core_(ControllerConfig{.wall_clock = [] { return 1.7e9; }}, recorder_) {}

  // Keeps what a handler returned, as the Hub would flush it.
  void keep(Outputs out) {
    for (Outgoing& d : out.datagrams) sent_.sent.push_back(std::move(d));
    for (json& e : out.events) events_.push_back(std::move(e));
  }
  CommandResult keep(Commanded c) {
    keep(std::move(c.out));
    return std::move(c.result);
  }
  // The core's entry points at now_ (t for stream), keeping what they return.
  CommandResult start(int id) { return keep(core_.start_experiment(now_, id)); }
  CommandResult stop(int id) { return keep(core_.stop_experiment(now_, id)); }
  CommandResult estop(const std::string& source) { return keep(core_.estop(now_, source)); }
  void stream(std::int64_t t) { keep(core_.stream(t)); }
  void tick() { keep(core_.tick(now_)); }
  void probe_result(const ProbeRequest& r, OldDaemon v) { keep(core_.on_probe_result(now_, r, v)); }
  void datagram(const udp::endpoint& from, std::span<const std::uint8_t> d) {
    keep(core_.on_datagram(now_, from, d));
  }

  Daemon& daemon(const std::string& name) {
    Daemon& d = daemons_[name];
    d.name = name;
    d.endpoint = udp::endpoint(boost::asio::ip::make_address("127.0.0.1"),
                               static_cast<unsigned short>(40000 + daemons_.size()));
    d.secret[0] = static_cast<std::uint8_t>(daemons_.size());
    return d;
  }
  // HELLO; returns the id from the WELCOME (0: none).
  std::uint32_t hello(Daemon& d) {
    protocol::Hello h;
    h.name = protocol::Name(d.name);
    h.secret = d.secret;
    h.params = {27, 1.42, 18.0, 9.47, 0.23, 0.101, 0};
    h.control_rate = 100, h.report_rate = 50;
    feed(d, h, 0);
    const auto w = sent_.to<protocol::Welcome>(d.endpoint);
    d.id = w.empty() ? 0 : w.back().second.robot_id;
    return d.id;
  }
  Daemon& join(const std::string& name) {
    Daemon& d = daemon(name);
    EXPECT_NE(hello(d), 0u) << name;
    return d;
  }
  void feed(Daemon& d, const protocol::Message& m, std::optional<std::uint32_t> sender = {}) {
    const auto bytes = protocol::datagram_of(m, sender.value_or(d.id), ++d.seq);
    Outputs out = core_.on_datagram(now_, d.endpoint, bytes);
    probe_ = out.probe;
    keep(std::move(out));
  }
  // ACKs the newest M the core sent d (with `status`).
  template <class M>
  void ack(Daemon& d, protocol::AckStatus status = protocol::AckStatus::kOk) {
    const auto sent = sent_.to<M>(d.endpoint);
    ASSERT_FALSE(sent.empty()) << "nothing of that type sent to " << d.name;
    feed(d, protocol::Ack{M::kType, sent.back().first, status});
  }
  template <class M>
  std::size_t count(const Daemon& d) const {
    return sent_.to<M>(d.endpoint).size();
  }
  // A STATE of d in the experiment `id`.
  protocol::State state(int id, protocol::Mode mode, double t, double e = 0.01) const {
    protocol::State s;
    s.experiment = static_cast<std::uint32_t>(id);
    s.mode = mode;
    s.t = t;
    s.x = t, s.y = 1, s.ex = e;
    s.input_seq = 1;
    return s;
  }

  // Runs the clock forward as testbed-server's timers would: a tick every 50 ms, the
  // stream at each of its deadlines. Every daemon not in silent_ PINGs before each tick
  // (its link stays connected).
  void run_for(std::int64_t ns) {
    const std::int64_t until = now_ + ns;
    while (true) {
      const std::int64_t due = core_.next_stream_ns();
      const std::int64_t next = std::min(next_tick_, due != 0 ? due : next_tick_);
      if (next > until) break;
      now_ = std::max(now_, next);
      if (due != 0 && due <= next_tick_) {
        stream(now_);
      } else {
        for (auto& [name, d] : daemons_)
          if (d.id != 0 && !silent_.count(name)) feed(d, protocol::Ping{++pings_});
        tick();
        next_tick_ = now_ + 50 * kMs;
      }
    }
    now_ = until;
  }
  // An id without a catalog, as the Hub's create does.
  int create(const std::string& scenario = two_agents(), bool auto_start = false) {
    const CommandResult can = core_.can_create();
    EXPECT_TRUE(can.ok()) << can.body;
    if (!can.ok()) return 0;
    const CommandResult r = keep(core_.add_experiment(
        now_, core_.next_id(), scenario::parse_scenario_text(scenario, "scenario"), auto_start));
    EXPECT_EQ(r.status, CommandStatus::kCreated) << r.body;
    return r.body["id"].get<int>();
  }
  std::vector<json> events(const std::string& kind) const {
    std::vector<json> out;
    for (const json& e : events_)
      if (e["kind"] == kind) out.push_back(e);
    return out;
  }
  // Creates the two-agent experiment, joins both daemons, ACKs their ASSIGNs and starts it.
  int running(const std::string& leader_loss = "stop") {
    Daemon& a1 = join("a1");
    Daemon& a2 = join("a2");
    const int id = create(two_agents(leader_loss, 20));
    ack<protocol::Assign>(a1);
    ack<protocol::Assign>(a2);
    const CommandResult r = start(id);
    EXPECT_EQ(r.status, CommandStatus::kOk) << r.body;
    ack<protocol::Start>(a1);
    ack<protocol::Start>(a2);
    return id;
  }

  std::int64_t now_ = 1000 * kS;
  std::int64_t next_tick_ = now_;
  SentLog sent_;
  FakeRecorder recorder_;
  ExperimentController core_;
  std::vector<json> events_;
  std::map<std::string, Daemon> daemons_;
  std::optional<ProbeRequest> probe_;
  std::set<std::string> silent_;  // daemons that send nothing by themselves
  std::uint32_t pings_ = 0;
};

}  // namespace testbed::server::test
