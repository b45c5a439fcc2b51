// Tests server/telemetry.* with fake sinks (no sockets): one serialization per message for
// every client, hello and its history, the client limit, stop, bad sources, the timer; the
// latency bookkeeping on made-up times (percentiles, the ring's bound, only states new to a
// snapshot counted) and GET /api/telemetry; then Hub::snapshot, Hub::current_experiment,
// Hub::state_arrivals and the event hook from a Hub on loopback UDP.
#include "server/telemetry.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <numeric>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "protocol/clock.h"
#include "protocol/messages.h"
#include "server/http_server.h"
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

// ---- latencies ------------------------------------------------------------------------

TEST(LatencyRing, NearestRankPercentilesOfTheValuesHeld) {
  LatencyRing ring(1000);
  EXPECT_EQ(ring.summary().count, 0u);  // nothing yet: zeros
  EXPECT_EQ(ring.summary().p50, 0.0);
  std::vector<double> v(100);
  std::iota(v.begin(), v.end(), 1.0);  // 1..100, in a shuffled order
  std::shuffle(v.begin(), v.end(), std::mt19937(7));
  for (const double x : v) ring.add(x);
  const LatencySummary s = ring.summary();
  EXPECT_EQ(s.p50, 50.0);  // the smallest value with at least half of them at or below it
  EXPECT_EQ(s.p99, 99.0);
  EXPECT_EQ(s.max, 100.0);
  EXPECT_DOUBLE_EQ(s.mean, 50.5);
  EXPECT_EQ(s.count, 100u);
  LatencyRing one(4);
  one.add(7.5);
  EXPECT_EQ(one.summary().p50, 7.5);
  EXPECT_EQ(one.summary().p99, 7.5);
  EXPECT_THROW(LatencyRing(0), std::invalid_argument);
}

TEST(LatencyRing, HoldsOnlyTheLastCapacityValues) {
  LatencyRing ring(10);
  for (int i = 1; i <= 25; ++i) ring.add(i);
  EXPECT_EQ(ring.size(), 10u);  // 16..25; 1..15 were overwritten
  EXPECT_EQ(ring.capacity(), 10u);
  const LatencySummary s = ring.summary();
  EXPECT_EQ(s.count, 25u);  // every value ever given
  EXPECT_EQ(s.p50, 20.0);
  EXPECT_EQ(s.p99, 25.0);
  EXPECT_EQ(s.max, 25.0);
  EXPECT_DOUBLE_EQ(s.mean, 20.5);
}

TEST(SnapshotLatency, CountsAStateOnlyInTheFirstSnapshotThatHoldsIt) {
  SnapshotLatency l;
  // Robots a and b; their latest states arrived at 100 and 900 ns; built at 1000, sent at 1500.
  l.record(1000, std::vector<std::int64_t>{100, 900}, 1500);
  EXPECT_EQ(l.state_to_snapshot().count, 2u);
  EXPECT_DOUBLE_EQ(l.state_to_snapshot().max, 1.4);  // [µs]
  // Neither has sent anything new: the next snapshot holds the same states again.
  l.record(2000, std::vector<std::int64_t>{100, 900}, 2500);
  EXPECT_EQ(l.state_to_snapshot().count, 2u);
  // a's new state arrived at 2100, after that snapshot was built.
  l.record(3000, std::vector<std::int64_t>{2100, 900}, 3100);
  EXPECT_EQ(l.state_to_snapshot().count, 3u);
  // b's state of 3800 is new; a's of 2100 went out at 3100 already.
  l.record(4000, std::vector<std::int64_t>{2100, 3800}, 4200);
  const LatencySummary s = l.state_to_snapshot();
  EXPECT_EQ(s.count, 4u);
  EXPECT_DOUBLE_EQ(s.p50, 0.6);  // of 1.4, 0.6, 1.0 and 0.4 µs
  EXPECT_DOUBLE_EQ(s.max, 1.4);
  EXPECT_DOUBLE_EQ(s.mean, 0.85);
  // A snapshot of robots that have no state yet adds nothing but its tick.
  l.record(5000, {}, 5050);
  EXPECT_EQ(l.state_to_snapshot().count, 4u);
  const LatencySummary t = l.tick();  // 0.5, 0.5, 0.1, 0.2, 0.05 µs
  EXPECT_EQ(t.count, 5u);
  EXPECT_DOUBLE_EQ(t.p50, 0.2);
  EXPECT_DOUBLE_EQ(t.max, 0.5);
}

TEST(SnapshotLatency, KeepsTheLastTenThousandStates) {
  SnapshotLatency l;
  std::vector<std::int64_t> arrivals(12'000);
  std::iota(arrivals.begin(), arrivals.end(), std::int64_t{0});  // 0..11 999 ns, all new
  l.record(20'000, arrivals, 20'000);
  EXPECT_EQ(l.states_held(), 10'000u);
  const LatencySummary s = l.state_to_snapshot();
  EXPECT_EQ(s.count, 12'000u);
  EXPECT_DOUBLE_EQ(s.max, 18.0);  // the oldest held arrived at 2000 ns: 18 µs before 20 000
}

// The Fixture's telemetry with a fake hub: the arrival times of its robots' latest states.
struct ArrivalsFixture : Fixture {
  ArrivalsFixture() {
    telemetry->set_state_arrivals([this](std::vector<std::int64_t>& a) {
      if (fail) throw std::runtime_error("no arrivals");
      a.insert(a.end(), arrivals.begin(), arrivals.end());
    });
  }
  std::vector<std::int64_t> arrivals;
  bool fail = false;
};

TEST(Telemetry, MeasuresEachStateFromItsArrivalUntilItsFirstSnapshotWasHandedOver) {
  ArrivalsFixture f;
  auto a = std::make_shared<FakeSink>();
  f.telemetry->add(a);
  const std::int64_t before = protocol::monotonic_ns();
  f.arrivals = {before, before};
  f.telemetry->tick();
  const std::int64_t after = protocol::monotonic_ns();
  LatencySummary s = f.telemetry->latency().state_to_snapshot();
  EXPECT_EQ(s.count, 2u);
  EXPECT_GE(s.p50, 0.0);
  EXPECT_LE(s.max, static_cast<double>(after - before) * 1e-3);
  f.telemetry->tick();  // the same states: nothing new
  EXPECT_EQ(f.telemetry->latency().state_to_snapshot().count, 2u);
  f.arrivals[1] = protocol::monotonic_ns();  // one robot sent a new one
  f.telemetry->tick();
  EXPECT_EQ(f.telemetry->latency().state_to_snapshot().count, 3u);
  EXPECT_EQ(f.telemetry->latency().tick().count, 3u);
  EXPECT_EQ(a->got.size(), 4u);  // hello and the three snapshots
}

TEST(Telemetry, ASnapshotNotSentCountsNothingAndBrokenArrivalsStillSendIt) {
  asio::io_context io;
  bool snapshot_fails = true;
  auto t = std::make_shared<Telemetry>(
      io, TelemetryConfig{},
      [&]() -> json {
        if (snapshot_fails) throw std::runtime_error("no snapshot");
        return json::object();
      },
      [] { return json(); });
  std::vector<std::int64_t> arrivals{protocol::monotonic_ns()};
  bool arrivals_fail = false;
  t->set_state_arrivals([&](std::vector<std::int64_t>& a) {
    if (arrivals_fail) throw std::runtime_error("no arrivals");
    a = arrivals;
  });
  t->tick();  // no snapshot went out: the state is still new
  EXPECT_EQ(t->latency().state_to_snapshot().count, 0u);
  EXPECT_EQ(t->latency().tick().count, 0u);
  snapshot_fails = false;
  t->tick();
  EXPECT_EQ(t->latency().state_to_snapshot().count, 1u);
  arrivals_fail = true;
  arrivals[0] = protocol::monotonic_ns();
  EXPECT_NO_THROW(t->tick());
  EXPECT_EQ(t->stats().snapshots, 2u);  // sent, unmeasured
  EXPECT_EQ(t->latency().state_to_snapshot().count, 1u);
  EXPECT_EQ(t->latency().tick().count, 2u);
}

TEST(Telemetry, ApiTelemetryReportsTheCountersAndLatencies) {
  Fixture f({.rate_hz = 25});
  Router router;
  add_telemetry_routes(router, f.telemetry,
                       [](std::vector<std::int64_t>& a) { a.push_back(protocol::monotonic_ns()); });
  auto a = std::make_shared<FakeSink>(), b = std::make_shared<FakeSink>();
  f.telemetry->add(a);
  f.telemetry->add(b);
  a->drops = 2;
  f.telemetry->tick();
  f.telemetry->publish_event({{"type", "event"}});
  HttpRequest request;
  request.method = "GET";
  request.target = "/api/telemetry";
  HttpResponse response = router.dispatch(request);
  ASSERT_EQ(response.status, 200);
  const json body = json::parse(response.body);
  EXPECT_EQ(body["rate_hz"], 25.0);
  EXPECT_EQ(body["clients"], 2);
  EXPECT_EQ(body["snapshots"], 1);
  EXPECT_EQ(body["events"], 1);
  EXPECT_EQ(body["hellos"], 1);
  EXPECT_EQ(body["dropped"], 2);
  for (const char* k : {"state_to_snapshot_us", "tick_us", "tick_cpu_us"}) {
    EXPECT_EQ(body[k]["count"], 1) << k;
    for (const char* p : {"p50", "p99", "max", "mean"})
      EXPECT_GE(body[k][p].get<double>(), 0.0) << k;
  }
  f.telemetry.reset();
  response = router.dispatch(request);
  EXPECT_EQ(response.status, 503);
  EXPECT_THROW(add_telemetry_routes(router, nullptr, {}), std::invalid_argument);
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
  // Without a catalog the hub creates at once.
  CommandStatus create(const std::string& scenario) {
    CommandStatus status = CommandStatus::kStoreError;
    hub_.create_experiment(scenario, false, [&](const CommandResult& r) { status = r.status; });
    return status;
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
  ASSERT_EQ(create(circle_pentagon()), CommandStatus::kCreated);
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
  ASSERT_EQ(create(circle_pentagon()), CommandStatus::kCreated);  // binds a1 and a3 at once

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

TEST_F(HubSnapshot, StateArrivalsAreThoseOfTheRobotsLatestStates) {
  hub_.start();
  Daemon& a1 = join("a1");
  join("a3");  // no STATE: not in the arrivals
  std::vector<std::int64_t> arrivals;
  hub_.state_arrivals(arrivals);
  EXPECT_TRUE(arrivals.empty());
  const std::int64_t before = protocol::monotonic_ns();
  protocol::State st;
  st.x = 1.5;
  send(a1, st);
  run_until([&] { return !robot(hub_.snapshot(), "a1")["x"].is_null(); });
  hub_.state_arrivals(arrivals);
  ASSERT_EQ(arrivals.size(), 1u);
  EXPECT_GE(arrivals[0], before);
  EXPECT_LE(arrivals[0], protocol::monotonic_ns());
}

}  // namespace
}  // namespace testbed::server
