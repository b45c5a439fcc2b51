// Tests server/telemetry.* with fake sinks (no sockets): one serialization per message for
// every client, hello and its history, the client limit, stop, bad sources, the timer; then
// Hub::snapshot, Hub::current_experiment and the event hook from a Hub on loopback UDP.
#include "server/telemetry.h"

#include <gtest/gtest.h>

#include <array>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "protocol/clock.h"
#include "protocol/messages.h"
#include "server/hub.h"

namespace testbed::server {
namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using nlohmann::json;
using namespace std::chrono_literals;

constexpr auto kHangGuard = 10s;  // only there so a broken test cannot hang ctest

struct FakeSink : TelemetrySink {
  struct Got {
    SharedMessage message;
    bool is_event;
  };
  std::vector<Got> got;
  std::uint64_t drops = 0;
  bool closed = false;
  std::function<void()> on_send;
  void send(SharedMessage m, bool is_event) override {
    got.push_back({std::move(m), is_event});
    if (on_send) on_send();
  }
  std::uint64_t dropped() const override { return drops; }
  void close() override { closed = true; }
  json parsed(std::size_t i) const { return json::parse(*got.at(i).message); }
};

// Snapshots numbered 0, 1, 2, ... and a fixed experiment.
struct Fixture {
  explicit Fixture(TelemetryConfig config = {}) {
    telemetry = std::make_shared<Telemetry>(
        io, config,
        [this] {
          return json{{"type", "snapshot"}, {"n", n++}};
        },
        [] {
          return json{{"id", 3}};
        });
  }
  asio::io_context io;
  int n = 0;
  std::shared_ptr<Telemetry> telemetry;
};

TEST(Telemetry, EachMessageIsSerializedOnceForEveryClient) {
  Fixture f;
  auto a = std::make_shared<FakeSink>(), b = std::make_shared<FakeSink>();
  ASSERT_TRUE(f.telemetry->add(a));
  ASSERT_TRUE(f.telemetry->add(b));
  f.telemetry->tick();
  f.telemetry->publish_event({{"type", "event"}, {"kind", "started"}});
  ASSERT_EQ(a->got.size(), 3u);
  ASSERT_EQ(b->got.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(a->got[i].message.get(), b->got[i].message.get());
  EXPECT_EQ(a->parsed(0)["type"], "hello");  // the same hello too: nothing changed between
  EXPECT_TRUE(a->got[0].is_event);
  EXPECT_EQ(a->parsed(1), json({{"type", "snapshot"}, {"n", 0}}));
  EXPECT_FALSE(a->got[1].is_event);
  EXPECT_EQ(a->parsed(2)["kind"], "started");
  EXPECT_TRUE(a->got[2].is_event);
  const Telemetry::Stats s = f.telemetry->stats();
  EXPECT_EQ(s.snapshots, 1u);
  EXPECT_EQ(s.events, 1u);
  EXPECT_EQ(s.hellos, 1u);
  EXPECT_EQ(s.clients, 2u);
}

TEST(Telemetry, HelloCarriesTheExperimentAndTheLastSnapshotsOldestFirst) {
  Fixture f({.rate_hz = 20, .history_s = 1});
  for (int i = 0; i < 30; ++i) f.telemetry->tick();
  const json hello = json::parse(*f.telemetry->hello());
  EXPECT_EQ(hello["type"], "hello");
  EXPECT_EQ(hello["rate_hz"], 20.0);
  EXPECT_EQ(hello["experiment"], json({{"id", 3}}));
  ASSERT_EQ(hello["history"].size(), 20u);  // 1 s at 20 Hz
  for (int i = 0; i < 20; ++i) EXPECT_EQ(hello["history"][i]["n"], 10 + i);
  EXPECT_EQ(f.telemetry->hello().get(), f.telemetry->hello().get());  // cached until a tick
  const SharedMessage before = f.telemetry->hello();
  f.telemetry->publish_event({{"type", "event"}});
  EXPECT_NE(f.telemetry->hello().get(), before.get());  // the experiment may have changed
}

TEST(Telemetry, HistoryKeepsEveryKthSnapshotAtHighRates) {
  Fixture f({.rate_hz = 100, .history_s = 1, .history_max = 20});  // 100 in 1 s: every 5th
  for (int i = 0; i < 200; ++i) f.telemetry->tick();
  const json history = json::parse(*f.telemetry->hello())["history"];
  ASSERT_EQ(history.size(), 20u);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(history[i]["n"], 100 + 5 * i);
}

TEST(Telemetry, RefusesClientsPastTheLimitAndForgetsOnesThatWent) {
  Fixture f({.max_clients = 2});
  auto a = std::make_shared<FakeSink>(), b = std::make_shared<FakeSink>(),
       c = std::make_shared<FakeSink>();
  EXPECT_TRUE(f.telemetry->add(a));
  EXPECT_TRUE(f.telemetry->add(b));
  EXPECT_TRUE(f.telemetry->full());
  EXPECT_FALSE(f.telemetry->add(c));
  EXPECT_TRUE(c->got.empty());  // a refused client gets nothing, not even hello
  a.reset();                    // registration is weak: a client that is gone frees its slot
  EXPECT_EQ(f.telemetry->clients(), 1u);
  EXPECT_TRUE(f.telemetry->add(c));
  f.telemetry->remove(b.get());
  f.telemetry->remove(nullptr);  // fine
  f.telemetry->tick();
  EXPECT_EQ(b->got.size(), 1u);  // hello only
  EXPECT_EQ(c->got.size(), 2u);
  EXPECT_FALSE(f.telemetry->add(nullptr));
}

TEST(Telemetry, AClientLeavingWhileBeingSentToDoesNotDisturbTheOthers) {
  Fixture f;
  auto a = std::make_shared<FakeSink>(), b = std::make_shared<FakeSink>();
  f.telemetry->add(a);
  f.telemetry->add(b);
  a->on_send = [&] { f.telemetry->remove(a.get()); };
  f.telemetry->tick();
  f.telemetry->tick();
  EXPECT_EQ(a->got.size(), 2u);  // hello and the first snapshot
  EXPECT_EQ(b->got.size(), 3u);
  EXPECT_EQ(f.telemetry->clients(), 1u);
}

TEST(Telemetry, StatsSumTheClientsDrops) {
  Fixture f;
  auto a = std::make_shared<FakeSink>(), b = std::make_shared<FakeSink>();
  f.telemetry->add(a);
  f.telemetry->add(b);
  a->drops = 3;
  b->drops = 4;
  EXPECT_EQ(f.telemetry->stats().dropped, 7u);
}

TEST(Telemetry, StopClosesEveryClientAndRefusesNewOnes) {
  Fixture f;
  auto a = std::make_shared<FakeSink>();
  f.telemetry->add(a);
  f.telemetry->stop();
  EXPECT_TRUE(a->closed);
  EXPECT_EQ(f.telemetry->clients(), 0u);
  EXPECT_FALSE(f.telemetry->add(std::make_shared<FakeSink>()));
}

TEST(Telemetry, ABrokenSourceSkipsTheSnapshotAndInvalidUtf8IsReplaced) {
  asio::io_context io;
  bool fail = true;
  auto t = std::make_shared<Telemetry>(
      io, TelemetryConfig{},
      [&]() -> json {
        if (fail) throw std::runtime_error("no snapshot");
        return {{"name", "bad \xff name"}};
      },
      []() -> json { throw std::runtime_error("no experiment"); });
  auto a = std::make_shared<FakeSink>();
  ASSERT_TRUE(t->add(a));  // hello with a null experiment
  EXPECT_TRUE(a->parsed(0)["experiment"].is_null());
  EXPECT_NO_THROW(t->tick());
  EXPECT_EQ(a->got.size(), 1u);
  fail = false;
  EXPECT_NO_THROW(t->tick());
  ASSERT_EQ(a->got.size(), 2u);
  EXPECT_EQ(a->parsed(1)["name"], "bad \xEF\xBF\xBD name");
}

TEST(Telemetry, TimerTicksUntilStoppedThenLeavesTheIoContextIdle) {
  asio::io_context io;
  std::shared_ptr<Telemetry> t;
  int ticks = 0;
  t = std::make_shared<Telemetry>(
      io, TelemetryConfig{.rate_hz = 100},
      [&] {
        if (++ticks == 5) t->stop();
        return json::object();
      },
      [] { return json(); });
  t->start();              // the first tick is at once
  io.run_for(kHangGuard);  // returns when the stopped timer leaves no work
  EXPECT_EQ(ticks, 5);
  EXPECT_EQ(t->stats().snapshots, 5u);
}

TEST(Telemetry, BadConfigOrSourcesOrOwnershipThrow) {
  asio::io_context io;
  auto snap = [] { return json(); };
  for (const TelemetryConfig& c :
       {TelemetryConfig{.rate_hz = 0}, TelemetryConfig{.rate_hz = 101},
        TelemetryConfig{.rate_hz = std::nan("")}, TelemetryConfig{.history_s = 0},
        TelemetryConfig{.history_max = 0}, TelemetryConfig{.max_clients = 0}})
    EXPECT_THROW(Telemetry(io, c, snap, snap), std::invalid_argument);
  EXPECT_THROW(Telemetry(io, {}, nullptr, snap), std::invalid_argument);
  Telemetry unowned(io, {}, snap, snap);
  EXPECT_THROW(unowned.start(), std::logic_error);
}

// ---- the hub's side --------------------------------------------------------------------

std::string circle_pentagon() {
  std::ifstream in(std::string(TESTBED_SOURCE_DIR) + "/scenarios/circle_pentagon.json");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

class HubSnapshot : public ::testing::Test {
 protected:
  HubSnapshot() : hub_(io_, {.udp = {asio::ip::make_address("127.0.0.1"), 0}, .verbose = false}) {
    hub_.on_event([this](const json& e) { events_.push_back(e); });
  }

  // A fake daemon: HELLO from its own socket, and its robot id from the WELCOME.
  struct Daemon {
    explicit Daemon(udp::socket s) : socket(std::move(s)) {}
    udp::socket socket;
    std::uint32_t id = 0, seq = 0;
    std::array<std::uint8_t, protocol::kMaxDatagram> rx{};
    udp::endpoint from;
  };
  Daemon& join(const std::string& name) {
    daemons_.push_back(std::make_unique<Daemon>(udp::socket(io_, udp::v4())));
    Daemon& d = *daemons_.back();
    protocol::Hello h;
    h.name = protocol::Name(name);
    h.params = {27, 1.42, 18.0, 9.47, 0.23, 0.101, 0};
    send(d, h);
    d.socket.async_receive_from(asio::buffer(d.rx), d.from,
                                [&d](boost::system::error_code ec, std::size_t n) {
                                  if (ec) return;
                                  const auto m = protocol::decode({d.rx.data(), n});
                                  if (const auto* w = std::get_if<protocol::Welcome>(&m.message))
                                    d.id = w->robot_id;
                                });
    run_until([&] { return d.id != 0; });
    return d;
  }
  void send(Daemon& d, const protocol::Message& msg) {
    std::array<std::uint8_t, protocol::kMaxDatagram> out{};
    protocol::Header header;
    header.sender = d.id;
    header.seq = ++d.seq;
    header.send_time_ns = protocol::monotonic_ns();
    const std::size_t n = protocol::encode(header, msg, out);
    d.socket.send_to(asio::buffer(out.data(), n),
                     {asio::ip::make_address("127.0.0.1"), hub_.udp_port()});
  }
  template <class Predicate>
  void run_until(Predicate done) {
    const auto deadline = std::chrono::steady_clock::now() + kHangGuard;
    while (!done() && std::chrono::steady_clock::now() < deadline) io_.run_one_for(10ms);
    ASSERT_TRUE(done());
  }
  json robot(const json& snapshot, const std::string& name) {
    for (const json& r : snapshot["robots"])
      if (r["name"] == name) return r;
    return nullptr;
  }

  asio::io_context io_;
  Hub hub_;
  std::vector<json> events_;
  std::vector<std::unique_ptr<Daemon>> daemons_;
};

TEST_F(HubSnapshot, WithoutRobotsOrExperiment) {
  const json s = hub_.snapshot();
  EXPECT_EQ(s["type"], "snapshot");
  EXPECT_TRUE(s["t_wall"].is_number());
  EXPECT_TRUE(s["experiment"].is_null());
  EXPECT_EQ(s["robots"], json::array());
  EXPECT_TRUE(hub_.current_experiment().is_null());
  EXPECT_TRUE(events_.empty());
}

TEST_F(HubSnapshot, CreatedExperimentAndItsEvent) {
  ASSERT_EQ(hub_.create_experiment(circle_pentagon()).status, 201);
  const json s = hub_.snapshot();
  EXPECT_EQ(s["experiment"],
            json({{"id", 1}, {"status", "created"}, {"t", 0.0}, {"duration", 60.0}}));
  EXPECT_EQ(hub_.current_experiment()["id"], 1);
  EXPECT_EQ(hub_.current_experiment()["name"], "circle-pentagon");
  ASSERT_EQ(events_.size(), 1u);
  const json& e = events_[0];
  EXPECT_EQ(e["type"], "event");
  EXPECT_EQ(e["kind"], "created");
  EXPECT_EQ(e["experiment"], 1);
  EXPECT_EQ(e["status"], "created");
  EXPECT_EQ(e["t"], 0.0);
  EXPECT_TRUE(e["agent"].is_null());
  EXPECT_EQ(e["detail"]["name"], "circle-pentagon");
  EXPECT_TRUE(e["t_wall"].is_number());
}

TEST_F(HubSnapshot, RobotsWithTheirStateLeaderAndLeaderPoint) {
  hub_.start();
  Daemon& a1 = join("a1");
  join("a3");  // follows a1
  join("x9");  // in no experiment
  protocol::State st;
  st.mode = protocol::Mode::kIdle;
  st.t = 0.5, st.x = 1.5, st.y = 2.5, st.theta = 0.25, st.v = 0.3, st.omega = -0.1;
  st.ex = 0.03, st.ey = -0.04, st.tau_r = 1.25, st.tau_l = -0.5;
  send(a1, st);
  run_until([&] { return !robot(hub_.snapshot(), "a1")["x"].is_null(); });
  ASSERT_EQ(hub_.create_experiment(circle_pentagon()).status, 201);  // binds a1 and a3 at once

  const json s = hub_.snapshot();
  ASSERT_EQ(s["robots"].size(), 3u);
  const json r1 = robot(s, "a1"), r3 = robot(s, "a3"), r9 = robot(s, "x9");
  EXPECT_TRUE(r1["link"] == "connected" || r1["link"] == "lost");  // lost only after a stall
  EXPECT_EQ(r1["mode"], "idle");
  EXPECT_EQ(r1["stop_reason"], "none");
  EXPECT_EQ(r1["t"], 0.5);
  EXPECT_EQ(r1["x"], 1.5);
  EXPECT_EQ(r1["y"], 2.5);
  EXPECT_EQ(r1["theta"], 0.25);
  EXPECT_EQ(r1["v"], 0.3);
  EXPECT_EQ(r1["omega"], -0.1);
  EXPECT_EQ(r1["e"], json({0.03, -0.04}));
  EXPECT_NEAR(r1["error"].get<double>(), 0.05, 1e-12);
  EXPECT_EQ(r1["tau"], json({1.25, -0.5}));
  EXPECT_TRUE(r1["rtt_ms"].is_number());
  EXPECT_TRUE(r1["loss_percent"].is_number());
  EXPECT_EQ(r1["leader"], "reference");
  EXPECT_EQ(r1["leader_point"], json({0.0, 0.0}));  // the circle's pd(0)
  EXPECT_EQ(r3["leader"], "a1");
  EXPECT_EQ(r3["leader_point"], json({1.5, 2.5}));  // a1's latest pose
  EXPECT_TRUE(r3["mode"].is_null());                // no STATE yet
  EXPECT_TRUE(r3["x"].is_null());
  EXPECT_TRUE(r9["leader"].is_null());
  EXPECT_TRUE(r9["leader_point"].is_null());
}

}  // namespace
}  // namespace testbed::server
