// Tests server/robot_registry.*: HELLO handling (new, repeated, back, name in use, full;
// who may take a name: the daemon's secret, a restarted daemon, an impostor), the
// lost-link sweep, datagram sequence accounting, InputLatency and to_json.
#include "server/robot_registry.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>

namespace testbed::server {
namespace {

using boost::asio::ip::make_address;
using boost::asio::ip::udp;
using Result = RobotRegistry::HelloResult;

const udp::endpoint kEp1(make_address("127.0.0.1"), 40001);
const udp::endpoint kEp2(make_address("127.0.0.1"), 40002);
const udp::endpoint kEp3(make_address("10.0.0.7"), 40001);
constexpr std::int64_t kT0 = 1'000'000'000'000;  // an arbitrary monotonic time [ns]

// A daemon's HELLO; `secret` stands for its process (its 16 bytes all that value).
protocol::Hello hello(const std::string& name,
                      protocol::PlantKind plant = protocol::PlantKind::kSim,
                      std::uint8_t secret = 1) {
  protocol::Hello h;
  h.secret.fill(secret);
  h.name = protocol::Name(name);
  h.plant = plant;
  h.params = {27, 1.42, 18.0, 9.47, 0.23, 0.101, 0};
  h.control_rate = 100;
  h.report_rate = 50;
  return h;
}

// ---- HELLO ---------------------------------------------------------------------------

TEST(RobotRegistry, NewNameGetsAnIdAndItsParameters) {
  RobotRegistry reg;
  RobotLink* l = nullptr;
  EXPECT_EQ(reg.hello(hello("a1"), kEp1, kT0, l), Result::kNew);
  ASSERT_NE(l, nullptr);
  EXPECT_NE(l->id, 0u);
  EXPECT_EQ(l->name, "a1");
  EXPECT_EQ(l->endpoint, kEp1);
  EXPECT_EQ(l->plant, protocol::PlantKind::kSim);
  EXPECT_TRUE(l->connected);
  EXPECT_EQ(l->joined_ns, kT0);
  EXPECT_EQ(l->last_seen_ns, kT0);
  EXPECT_EQ(l->params.m, 27);
  EXPECT_EQ(l->params.l, 0.23);
  EXPECT_FALSE(l->params.max_torque.has_value());
  EXPECT_EQ(reg.by_id(l->id), l);
  EXPECT_EQ(reg.by_name("a1"), l);
  EXPECT_EQ(reg.by_name("a2"), nullptr);
  EXPECT_EQ(reg.by_id(l->id + 1), nullptr);

  RobotLink* l2 = nullptr;
  protocol::Hello h2 = hello("a2", protocol::PlantKind::kHardware);
  h2.params.max_torque = 3.5;
  EXPECT_EQ(reg.hello(h2, kEp2, kT0 + 5, l2), Result::kNew);
  ASSERT_NE(l2, nullptr);
  EXPECT_NE(l2->id, l->id);
  EXPECT_EQ(l2->plant, protocol::PlantKind::kHardware);
  ASSERT_TRUE(l2->params.max_torque.has_value());
  EXPECT_EQ(*l2->params.max_torque, 3.5);
  EXPECT_EQ(reg.all().size(), 2u);
}

TEST(RobotRegistry, RepeatedHelloFromTheSameEndpointKeepsTheLink) {
  RobotRegistry reg;
  RobotLink* l = nullptr;
  ASSERT_EQ(reg.hello(hello("a1"), kEp1, kT0, l), Result::kNew);
  const std::uint32_t id = l->id;
  l->account(1);
  l->account(2);
  RobotLink* again = nullptr;
  EXPECT_EQ(reg.hello(hello("a1"), kEp1, kT0 + 100'000'000, again), Result::kBack);
  EXPECT_EQ(again, l);
  EXPECT_EQ(again->id, id);
  EXPECT_EQ(again->joined_ns, kT0);  // not a new join
  EXPECT_EQ(again->last_seen_ns, kT0 + 100'000'000);
  EXPECT_EQ(again->received, 2u);  // sequence accounting goes on
  EXPECT_EQ(reg.all().size(), 1u);
}

TEST(RobotRegistry, TheSameDaemonFromANewEndpointGetsItsNameBackWhileConnected) {
  // Its secret proves it: no probe, no waiting for the old endpoint to go silent.
  RobotRegistry reg;
  RobotLink* l = nullptr;
  ASSERT_EQ(reg.hello(hello("a1"), kEp1, kT0, l), Result::kNew);
  const std::uint32_t id = l->id;
  RobotLink* back = nullptr;
  EXPECT_EQ(reg.hello(hello("a1"), kEp2, kT0 + 1, back), Result::kBack);
  ASSERT_EQ(back, l);
  EXPECT_EQ(back->id, id);
  EXPECT_EQ(back->endpoint, kEp2);
  EXPECT_TRUE(back->connected);
  EXPECT_EQ(reg.all().size(), 1u);
}

TEST(RobotRegistry, TheSameDaemonBackAfterLostFromANewEndpointGetsTheSameId) {
  RobotRegistry reg;
  RobotLink* l = nullptr;
  ASSERT_EQ(reg.hello(hello("a1"), kEp1, kT0, l), Result::kNew);
  const std::uint32_t id = l->id;
  for (std::uint32_t s = 1; s <= 50; ++s) l->account(s);
  const auto lost = reg.sweep(kT0 + kLostAfterNs + 1);
  ASSERT_EQ(lost.size(), 1u);
  EXPECT_FALSE(l->connected);

  RobotLink* back = nullptr;
  const std::int64_t t = kT0 + 3'000'000'000;
  EXPECT_EQ(reg.hello(hello("a1"), kEp3, t, back), Result::kBack);
  ASSERT_NE(back, nullptr);
  EXPECT_EQ(back->id, id);
  EXPECT_EQ(back->endpoint, kEp3);
  EXPECT_TRUE(back->connected);
  EXPECT_EQ(back->joined_ns, t);
  EXPECT_EQ(back->received, 0u);  // a new endpoint: its accounting starts again
  EXPECT_EQ(reg.all().size(), 1u);
}

TEST(RobotRegistry, BackFromTheSameEndpointAfterLostRestartsTheSequence) {
  RobotRegistry reg;
  RobotLink* l = nullptr;
  ASSERT_EQ(reg.hello(hello("a1"), kEp1, kT0, l), Result::kNew);
  for (std::uint32_t s = 1; s <= 20; ++s) l->account(s);
  reg.sweep(kT0 + kLostAfterNs + 1);
  RobotLink* back = nullptr;
  EXPECT_EQ(reg.hello(hello("a1"), kEp1, kT0 + 2 * kLostAfterNs, back), Result::kBack);
  EXPECT_TRUE(back->connected);
  EXPECT_EQ(back->received, 0u);
  EXPECT_EQ(back->joined_ns, kT0 + 2 * kLostAfterNs);
}

// Issue 12 item 6: a second process took a1's name 0.35 s after the real daemon went
// silent (SIGSTOP). Another secret never takes a name unless the old daemon is proved
// gone, however long it has been silent.
TEST(RobotRegistry, AnotherSecretNeverTakesTheNameWhileTheOldDaemonIsAlive) {
  RobotRegistry reg;
  RobotLink* l = nullptr;
  ASSERT_EQ(reg.hello(hello("a1"), kEp1, kT0, l), Result::kNew);
  for (std::uint32_t s = 1; s <= 20; ++s) l->account(s);
  const std::uint32_t id = l->id;
  const protocol::Hello impostor = hello("a1", protocol::PlantKind::kSim, 2);
  for (const std::int64_t t : {kT0 + 1, kT0 + kLostAfterNs + 1, kT0 + 100'000'000'000}) {
    reg.sweep(t);
    RobotLink* other = nullptr;
    EXPECT_EQ(reg.hello(impostor, kEp2, t, other), Result::kUnproven) << t;
    EXPECT_EQ(reg.hello(impostor, kEp2, t, other, OldDaemon::kAlive), Result::kNameInUse) << t;
    EXPECT_EQ(other, nullptr);
    // The link is untouched: its endpoint, its secret, its accounting.
    EXPECT_EQ(l->endpoint, kEp1);
    EXPECT_EQ(l->last_seen_ns, kT0);
    EXPECT_EQ(l->received, 20u);
    EXPECT_EQ(l->secret, hello("a1").secret);
  }
  EXPECT_EQ(reg.all().size(), 1u);
  // The real daemon, presenting its secret, is taken back, from a new endpoint too.
  RobotLink* back = nullptr;
  EXPECT_EQ(reg.hello(hello("a1"), kEp3, kT0 + 100'000'000'001, back), Result::kBack);
  ASSERT_EQ(back, l);
  EXPECT_EQ(back->id, id);
  EXPECT_EQ(back->endpoint, kEp3);
  EXPECT_TRUE(back->connected);
}

TEST(RobotRegistry, ARestartedDaemonTakesTheNameOnceTheOldOneIsGone) {
  RobotRegistry reg;
  RobotLink* l = nullptr;
  ASSERT_EQ(reg.hello(hello("a1"), kEp1, kT0, l), Result::kNew);
  for (std::uint32_t s = 1; s <= 50; ++s) l->account(s);
  const std::uint32_t id = l->id;
  const protocol::Hello restarted = hello("a1", protocol::PlantKind::kSim, 3);
  // Even before the old link went silent (a quick restart): its socket is closed.
  RobotLink* back = nullptr;
  EXPECT_EQ(reg.hello(restarted, kEp2, kT0 + 1000, back), Result::kUnproven);
  EXPECT_EQ(reg.hello(restarted, kEp2, kT0 + 1000, back, OldDaemon::kGone), Result::kRestarted);
  ASSERT_EQ(back, l);
  EXPECT_EQ(back->id, id);  // the old id: the experiment's binding holds
  EXPECT_EQ(back->endpoint, kEp2);
  EXPECT_EQ(back->secret, restarted.secret);
  EXPECT_EQ(back->received, 0u);  // a new process numbers its datagrams from 1 again
  EXPECT_EQ(back->joined_ns, kT0 + 1000);
  EXPECT_TRUE(back->connected);
  // Now the new secret owns the name: the old process (were it alive after all) has to
  // prove the new one gone.
  RobotLink* old = nullptr;
  EXPECT_EQ(reg.hello(hello("a1"), kEp1, kT0 + 2000, old), Result::kUnproven);
  EXPECT_EQ(reg.hello(hello("a1"), kEp1, kT0 + 2000, old, OldDaemon::kAlive), Result::kNameInUse);
  EXPECT_EQ(reg.hello(restarted, kEp2, kT0 + 3000, back), Result::kBack);
  EXPECT_EQ(reg.all().size(), 1u);
}

TEST(RobotRegistry, ANewNameIsTakenWhateverIsSaidOfAnOldDaemon) {
  RobotRegistry reg;
  RobotLink* l = nullptr;
  EXPECT_EQ(reg.hello(hello("a1"), kEp1, kT0, l, OldDaemon::kAlive), Result::kNew);
  EXPECT_EQ(reg.hello(hello("a2", protocol::PlantKind::kSim, 2), kEp2, kT0, l, OldDaemon::kGone),
            Result::kNew);
  EXPECT_EQ(reg.all().size(), 2u);
}

TEST(RobotRegistry, FullRegistryRefusesNewNamesButNotKnownOnes) {
  RobotRegistry reg(2);
  RobotLink* l = nullptr;
  ASSERT_EQ(reg.hello(hello("a1"), kEp1, kT0, l), Result::kNew);
  ASSERT_EQ(reg.hello(hello("a2"), kEp2, kT0, l), Result::kNew);
  l = nullptr;
  EXPECT_EQ(reg.hello(hello("a3"), kEp3, kT0, l), Result::kFull);
  EXPECT_EQ(l, nullptr);
  EXPECT_EQ(reg.by_name("a3"), nullptr);
  EXPECT_EQ(reg.all().size(), 2u);
  EXPECT_EQ(reg.hello(hello("a1"), kEp1, kT0 + 1, l), Result::kBack);
}

// ---- sweep ---------------------------------------------------------------------------

TEST(RobotRegistry, SweepMarksSilentLinksLostOnce) {
  RobotRegistry reg;
  RobotLink *a = nullptr, *b = nullptr;
  reg.hello(hello("a1"), kEp1, kT0, a);
  reg.hello(hello("a2"), kEp2, kT0 + 200'000'000, b);
  EXPECT_TRUE(reg.sweep(kT0 + kLostAfterNs).empty());  // exactly kLostAfterNs: not yet
  const auto lost = reg.sweep(kT0 + kLostAfterNs + 1);
  ASSERT_EQ(lost.size(), 1u);
  EXPECT_EQ(lost[0], a);
  EXPECT_FALSE(a->connected);
  EXPECT_TRUE(b->connected);
  EXPECT_TRUE(reg.sweep(kT0 + kLostAfterNs + 2).empty());  // already lost: not again
  // Traffic keeps a link alive.
  b->last_seen_ns = kT0 + 600'000'000;
  EXPECT_TRUE(reg.sweep(kT0 + 600'000'000 + kLostAfterNs).empty());
  const auto later = reg.sweep(kT0 + 600'000'000 + kLostAfterNs + 1);
  ASSERT_EQ(later.size(), 1u);
  EXPECT_EQ(later[0], b);
  EXPECT_NE(reg.by_id(a->id), nullptr);  // lost links are kept, to come back
}

// ---- sequence accounting -------------------------------------------------------------

TEST(RobotLink, AccountsGapsLateDatagramsAndLoss) {
  RobotLink l;
  EXPECT_EQ(l.loss_percent(), 0.0);
  EXPECT_TRUE(l.account(10));
  EXPECT_EQ(l.first_seq, 10u);
  EXPECT_EQ(l.max_seq, 10u);
  EXPECT_TRUE(l.account(11));
  EXPECT_TRUE(l.account(12));
  EXPECT_TRUE(l.account(15));  // 13 and 14 missing
  EXPECT_EQ(l.gaps, 2u);
  EXPECT_EQ(l.max_seq, 15u);
  EXPECT_EQ(l.received, 4u);
  EXPECT_NEAR(l.loss_percent(), 100.0 * 2 / 6, 1e-9);
  EXPECT_FALSE(l.account(13));  // late: reordered
  EXPECT_EQ(l.late, 1u);
  // gaps count what is still missing: 13 came late (a sender whose two threads numbered
  // two datagrams in one order and sent them in the other made a "gap" of one that way).
  EXPECT_EQ(l.gaps, 1u);
  EXPECT_EQ(l.max_seq, 15u);
  EXPECT_NEAR(l.loss_percent(), 100.0 * 1 / 6, 1e-9);
  EXPECT_FALSE(l.account(12));  // a duplicate is late too, and fills nothing
  EXPECT_EQ(l.late, 2u);
  EXPECT_EQ(l.gaps, 1u);
  EXPECT_GE(l.loss_percent(), 0.0);  // never negative with duplicates
  EXPECT_TRUE(l.account(16));
  EXPECT_EQ(l.gaps, 1u);
  EXPECT_FALSE(l.account(14));
  EXPECT_EQ(l.gaps, 0u);
}

TEST(RobotLink, NoLossWithoutGaps) {
  RobotLink l;
  for (std::uint32_t s = 1; s <= 1000; ++s) EXPECT_TRUE(l.account(s));
  EXPECT_EQ(l.received, 1000u);
  EXPECT_EQ(l.gaps, 0u);
  EXPECT_EQ(l.late, 0u);
  EXPECT_EQ(l.loss_percent(), 0.0);
}

TEST(RobotLink, ASenderRestartingItsSequenceStartsTheAccountingAgain) {
  RobotLink l;
  // First heard of long after it started (the server restarted), with losses.
  for (std::uint32_t s = 5000; s <= 5100; s += 2) l.account(s);
  EXPECT_GT(l.gaps, 0u);
  EXPECT_GT(l.loss_percent(), 40.0);
  // It restarts: its numbering begins at 1 again.
  EXPECT_TRUE(l.account(1));
  EXPECT_EQ(l.first_seq, 1u);
  EXPECT_EQ(l.max_seq, 1u);
  EXPECT_EQ(l.received, 1u);
  EXPECT_EQ(l.gaps, 0u);
  EXPECT_EQ(l.late, 0u);
  EXPECT_TRUE(l.account(2));
  EXPECT_EQ(l.loss_percent(), 0.0);
  // A datagram only a little older than the first one seen is late, not a restart.
  RobotLink m;
  m.account(5000);
  m.account(5001);
  EXPECT_FALSE(m.account(4990));
  EXPECT_EQ(m.late, 1u);
  EXPECT_EQ(m.first_seq, 5000u);
}

TEST(RobotLink, ResetSequenceClearsTheCounters) {
  RobotLink l;
  l.account(3);
  l.account(9);
  l.account(4);
  l.reset_sequence();
  EXPECT_EQ(l.received, 0u);
  EXPECT_EQ(l.gaps, 0u);
  EXPECT_EQ(l.late, 0u);
  EXPECT_EQ(l.loss_percent(), 0.0);
  EXPECT_TRUE(l.account(100));
  EXPECT_EQ(l.first_seq, 100u);
}

TEST(RobotLink, ArriveTellsDuplicatesFromReorderedDatagrams) {
  using A = RobotLink::Arrival;
  RobotLink l;
  EXPECT_EQ(l.arrive(100), A::kNewest);
  EXPECT_EQ(l.arrive(100), A::kDuplicate);  // the same datagram twice
  EXPECT_EQ(l.arrive(103), A::kNewest);
  EXPECT_EQ(l.arrive(102), A::kLate);  // reordered: new to us, but older than 103
  EXPECT_EQ(l.arrive(102), A::kDuplicate);
  EXPECT_EQ(l.arrive(103), A::kDuplicate);
  EXPECT_EQ(l.arrive(101), A::kLate);
  EXPECT_EQ(l.duplicates, 3u);
  EXPECT_EQ(l.late, 5u);
  EXPECT_EQ(l.received, 4u);  // each datagram once
  EXPECT_EQ(l.loss_percent(), 0.0);
  // A jump of more than the window: the old ones are late, and no longer told apart.
  EXPECT_EQ(l.arrive(300), A::kNewest);
  EXPECT_EQ(l.arrive(299), A::kLate);
  EXPECT_EQ(l.arrive(299), A::kDuplicate);
  EXPECT_EQ(l.arrive(103), A::kLate);
  l.reset_sequence();
  EXPECT_EQ(l.duplicates, 0u);
  EXPECT_EQ(l.arrive(5), A::kNewest);
}

// ---- InputLatency --------------------------------------------------------------------

TEST(InputLatency, NoSamplesGivesZero) {
  const InputLatency lat;
  EXPECT_EQ(lat.count(), 0u);
  EXPECT_EQ(lat.percentile_us(50), 0.0);
  EXPECT_EQ(lat.percentile_us(99), 0.0);
}

TEST(InputLatency, PercentilesOfKnownRoundTrips) {
  InputLatency lat;
  // Inputs 1..100 sent 1 ms apart; input i comes back used after i µs, in shuffled order
  // of size (the samples are sorted by value, not by arrival).
  for (std::uint32_t i = 1; i <= 100; ++i) lat.sent(i, kT0 + i * 1'000'000);
  for (std::uint32_t k = 0; k < 100; ++k) {
    const std::uint32_t i = 1 + (k * 37) % 100;
    lat.used(i, kT0 + i * 1'000'000 + i * 1'000);
  }
  EXPECT_EQ(lat.count(), 100u);
  EXPECT_DOUBLE_EQ(lat.percentile_us(0), 1.0);
  EXPECT_DOUBLE_EQ(lat.percentile_us(100), 100.0);
  const double p50 = lat.percentile_us(50), p99 = lat.percentile_us(99);
  EXPECT_GE(p50, 50.0);
  EXPECT_LE(p50, 51.0);
  EXPECT_GE(p99, 99.0);
  EXPECT_LE(p99, 100.0);
}

TEST(InputLatency, OneSampleIsEveryPercentile) {
  InputLatency lat;
  lat.sent(42, 1'000'000);
  lat.used(42, 1'750'000);
  EXPECT_EQ(lat.count(), 1u);
  EXPECT_DOUBLE_EQ(lat.percentile_us(0), 750.0);
  EXPECT_DOUBLE_EQ(lat.percentile_us(50), 750.0);
  EXPECT_DOUBLE_EQ(lat.percentile_us(99), 750.0);
}

TEST(InputLatency, IgnoresUnknownAndDuplicateSeqs) {
  InputLatency lat;
  lat.sent(10, 0);
  lat.sent(11, 1'000'000);
  lat.sent(12, 2'000'000);
  lat.used(0, 5'000'000);  // a STATE that used no input yet
  lat.used(99, 5'000'000);  // never sent to this robot
  EXPECT_EQ(lat.count(), 0u);
  lat.used(10, 300'000);
  lat.used(10, 320'000);  // the next STATE still used input 10 (holding)
  lat.used(10, 340'000);
  EXPECT_EQ(lat.count(), 1u);
  lat.used(11, 1'400'000);
  EXPECT_EQ(lat.count(), 2u);
  // A reordered STATE that used input 10 again: not the first STATE that used it.
  lat.used(10, 1'500'000);
  EXPECT_EQ(lat.count(), 2u);
  lat.used(12, 2'500'000);
  EXPECT_EQ(lat.count(), 3u);
  EXPECT_DOUBLE_EQ(lat.percentile_us(0), 300.0);
  EXPECT_DOUBLE_EQ(lat.percentile_us(100), 500.0);
}

TEST(InputLatency, ASendOverwrittenByAMuchLaterOneIsUnknown) {
  InputLatency lat;
  lat.sent(5, 1000);
  lat.sent(5 + 512, 2000);  // same slot of the ring of sent inputs
  lat.used(5, 9000);
  EXPECT_EQ(lat.count(), 0u);
  lat.used(5 + 512, 4000);
  EXPECT_EQ(lat.count(), 1u);
  EXPECT_DOUBLE_EQ(lat.percentile_us(50), 2.0);
}

// ---- to_json -------------------------------------------------------------------------

TEST(RobotRegistry, ToJsonHasTheLinkFields) {
  RobotRegistry reg;
  RobotLink* l = nullptr;
  reg.hello(hello("a1"), kEp3, kT0, l);
  l->rtt_ns = 1'500'000;
  l->clock_offset_ns = -2'000'000;
  l->account(1);
  l->account(2);
  l->account(4);
  l->states = 7;
  const nlohmann::json j = to_json(*l, kT0 + 250'000'000);
  EXPECT_EQ(j.at("id"), l->id);
  EXPECT_EQ(j.at("name"), "a1");
  EXPECT_EQ(j.at("plant"), "sim");
  EXPECT_EQ(j.at("endpoint"), "10.0.0.7:40001");
  EXPECT_EQ(j.at("link"), "connected");
  EXPECT_DOUBLE_EQ(j.at("last_seen_s").get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(j.at("rtt_ms").get<double>(), 1.5);
  EXPECT_DOUBLE_EQ(j.at("clock_offset_ms").get<double>(), -2.0);
  EXPECT_NEAR(j.at("loss_percent").get<double>(), 25.0, 1e-9);
  EXPECT_EQ(j.at("datagrams"), 3);
  EXPECT_EQ(j.at("sequence_gaps"), 1);
  EXPECT_EQ(j.at("late_datagrams"), 0);
  EXPECT_EQ(j.at("states"), 7);
  ASSERT_TRUE(j.contains("input_roundtrip_us"));
  EXPECT_EQ(j.at("input_roundtrip_us").at("count"), 0);
  EXPECT_EQ(j.at("params").at("m"), 27.0);
  EXPECT_EQ(j.at("params").at("r"), 0.101);
  EXPECT_TRUE(j.at("params").at("max_torque").is_null());
  EXPECT_TRUE(j.at("state").is_null());

  reg.sweep(kT0 + kLostAfterNs + 1);
  EXPECT_EQ(to_json(*l, kT0 + kLostAfterNs + 1).at("link"), "lost");
}

TEST(RobotRegistry, ToJsonHasTheNewestState) {
  RobotLink l;
  l.name = "a2";
  protocol::State s;
  s.experiment = 4, s.t = 12.5, s.mode = protocol::Mode::kHolding;
  s.stop_reason = protocol::StopReason::kNone;
  s.x = 1, s.y = 2, s.theta = 0.5, s.v = 0.4, s.omega = 0.1;
  s.ex = 0.03, s.ey = -0.04, s.u1 = 5, s.u2 = -1, s.tau_r = 0.2, s.tau_l = 0.3;
  s.input_seq = 77, s.input_age = 0.3, s.overruns = 2, s.ticks = 1250, s.exec_time_max_us = 40;
  s.has_true_pose = 1, s.true_x = 1.01, s.true_y = 2.02, s.true_theta = 0.49;
  l.state = s;
  const nlohmann::json st = to_json(l, 0).at("state");
  EXPECT_EQ(st.at("experiment"), 4);
  EXPECT_EQ(st.at("t"), 12.5);
  EXPECT_EQ(st.at("mode"), protocol::to_string(protocol::Mode::kHolding));
  EXPECT_EQ(st.at("stop_reason"), protocol::to_string(protocol::StopReason::kNone));
  EXPECT_EQ(st.at("e"), nlohmann::json({0.03, -0.04}));
  EXPECT_NEAR(st.at("error").get<double>(), 0.05, 1e-12);
  EXPECT_EQ(st.at("input_seq"), 77);
  EXPECT_EQ(st.at("ticks"), 1250);
  EXPECT_EQ(st.at("true_pose"), nlohmann::json({1.01, 2.02, 0.49}));
  for (const char* k : {"x", "y", "theta", "v", "omega", "u1", "u2", "tau_r", "tau_l",
                        "input_age", "overruns", "exec_time_max_us"})
    EXPECT_TRUE(st.contains(k)) << k;
  l.state->has_true_pose = 0;
  EXPECT_FALSE(to_json(l, 0).at("state").contains("true_pose"));
}

}  // namespace
}  // namespace testbed::server
