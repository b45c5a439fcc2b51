// The HTTP admission policy (server/http_admission.*) on a fake clock: slow and idle
// clients never keep a new connection (an E-STOP) out; busy ones are never evicted.
#include "server/http_admission.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace testbed::server {
namespace {

using namespace std::chrono_literals;
using Phase = ConnectionPhase;
const AdmissionClock::time_point kT0{1000s};  // the fake clock's start

struct Table {
  std::vector<std::string> peers;  // owns the strings the views point into
  std::vector<ConnectionView> open;
  void add(const std::string& peer, Phase phase, AdmissionClock::time_point since,
           bool reserved = false) {
    peers.reserve(1024);  // the views keep pointing at the strings
    peers.push_back(peer);
    open.push_back({open.size() + 1, peers.back(), phase, since, reserved});
  }
  Admission admit(const AdmissionLimits& l, AdmissionClock::time_point now,
                  const std::string& peer) const {
    return server::admit(l, now, peer, open);
  }
};

AdmissionLimits small() {
  AdmissionLimits l;
  l.max_connections = 10;
  l.max_per_peer = 4;
  l.reserve = 2;
  return l;
}

TEST(HttpAdmission, AcceptsWhileOrdinarySlotsAreFree) {
  Table t;
  for (int i = 0; i < 7; ++i) t.add("10.0.0." + std::to_string(i), Phase::kBusy, kT0);
  const Admission a = t.admit(small(), kT0, "10.0.0.9");
  EXPECT_TRUE(a.accepted());
  EXPECT_FALSE(a.evict);
  EXPECT_FALSE(a.reserved);
}

TEST(HttpAdmission, APeerAtItsLimitEvictsItsOwnOldestSlowConnection) {
  Table t;
  t.add("127.0.0.1", Phase::kReading, kT0 + 2s);
  t.add("127.0.0.1", Phase::kReading, kT0 + 1s);  // the oldest
  t.add("127.0.0.1", Phase::kBusy, kT0);          // older, but busy
  t.add("127.0.0.1", Phase::kReading, kT0 + 3s);
  t.add("10.0.0.5", Phase::kIdle, kT0 - 50s);  // another peer's: not touched
  const Admission a = t.admit(small(), kT0 + 4s, "127.0.0.1");
  ASSERT_TRUE(a.accepted());
  ASSERT_TRUE(a.evict);
  EXPECT_EQ(*a.evict, 2u);
}

TEST(HttpAdmission, APeerWhoseConnectionsAreAllBusyGetsTheReserveThenIsRefused) {
  Table t;
  for (int i = 0; i < 4; ++i) t.add("127.0.0.1", Phase::kBusy, kT0);
  const Admission a = t.admit(small(), kT0, "127.0.0.1");
  ASSERT_TRUE(a.accepted());
  EXPECT_TRUE(a.reserved);
  EXPECT_FALSE(a.evict);
  t.add("127.0.0.1", Phase::kBusy, kT0, true);
  t.add("127.0.0.1", Phase::kBusy, kT0, true);  // the reserve (2) is used up
  const Admission refused = t.admit(small(), kT0, "127.0.0.1");
  EXPECT_FALSE(refused.accepted());
  EXPECT_STREQ(refused.reason, "peer_limit");
}

TEST(HttpAdmission, AFullTableEvictsTheOldestNotBusyConnectionOfAnyPeer) {
  Table t;  // 8 ordinary slots (10 − reserve 2), from 4 peers
  for (int p = 0; p < 4; ++p) {
    t.add("10.0.0." + std::to_string(p), Phase::kBusy, kT0 - 100s);
    t.add("10.0.0." + std::to_string(p), p == 2 ? Phase::kIdle : Phase::kReading,
          kT0 + std::chrono::seconds(p));
  }
  const Admission a = t.admit(small(), kT0 + 4s, "10.0.0.9");
  ASSERT_TRUE(a.accepted());
  ASSERT_TRUE(a.evict);
  EXPECT_EQ(*a.evict, 2u);  // 10.0.0.0's reading connection, since kT0: the oldest not busy
  EXPECT_FALSE(a.reserved);
}

TEST(HttpAdmission, OverdueAndClosingConnectionsGoBeforeOlderLiveOnes) {
  AdmissionLimits l = small();
  Table t;
  for (int i = 0; i < 6; ++i) t.add("10.0.0." + std::to_string(i), Phase::kBusy, kT0);
  t.add("10.0.1.1", Phase::kIdle, kT0 - 30s);    // idle 30 s: within idle_timeout
  t.add("10.0.1.2", Phase::kReading, kT0 - 6s);  // header 6 s: past header_timeout
  Admission a = t.admit(l, kT0, "10.0.2.1");
  ASSERT_TRUE(a.evict);
  EXPECT_EQ(*a.evict, 8u);  // overdue first, though younger
  t.open.back().phase = Phase::kReading;
  t.open.back().since = kT0 - 1s;  // no longer overdue
  t.open[6].phase = Phase::kClosing;
  t.open[6].since = kT0 - 1s;  // answered, draining
  a = t.admit(l, kT0, "10.0.2.1");
  ASSERT_TRUE(a.evict);
  EXPECT_EQ(*a.evict, 7u);
}

TEST(HttpAdmission, AFullTableOfBusyConnectionsLeavesTheReserveThenRefuses) {
  Table t;
  for (int i = 0; i < 8; ++i) t.add("10.0.0." + std::to_string(i), Phase::kBusy, kT0);
  Admission a = t.admit(small(), kT0, "10.0.0.9");
  ASSERT_TRUE(a.accepted());
  EXPECT_TRUE(a.reserved);
  EXPECT_FALSE(a.evict);
  t.add("10.0.0.9", Phase::kReading, kT0, true);
  // The reserved reader is now the one connection not busy: the next one replaces it
  // and takes its reserved slot.
  a = t.admit(small(), kT0 + 1s, "10.0.0.10");
  ASSERT_TRUE(a.accepted());
  ASSERT_TRUE(a.evict);
  EXPECT_EQ(*a.evict, 9u);
  EXPECT_TRUE(a.reserved);
  t.open.back().phase = Phase::kBusy;  // serving its E-STOP instead
  a = t.admit(small(), kT0 + 1s, "10.0.0.10");
  ASSERT_TRUE(a.accepted());
  EXPECT_TRUE(a.reserved);  // the second reserved slot
  t.add("10.0.0.10", Phase::kBusy, kT0, true);
  a = t.admit(small(), kT0 + 1s, "10.0.0.11");
  EXPECT_FALSE(a.accepted());
  EXPECT_STREQ(a.reason, "full");
}

TEST(HttpAdmission, AnOrdinaryVictimGoesBeforeAReservedOneSoTheNewConnectionServesAnything) {
  AdmissionLimits l = small();
  Table t;
  for (int i = 0; i < 7; ++i) t.add("10.0.0." + std::to_string(i), Phase::kBusy, kT0);
  t.add("10.0.1.1", Phase::kIdle, kT0 - 1s);                         // ordinary, idle
  t.add("10.0.1.2", Phase::kClosing, kT0 - 10s, /*reserved=*/true);  // reserved, overdue
  const Admission a = t.admit(l, kT0, "10.0.2.1");
  ASSERT_TRUE(a.evict);
  EXPECT_EQ(*a.evict, 8u);
  EXPECT_FALSE(a.reserved);
}

// The attack of issue 12.5: 300 clients from one address trickle their header a byte per
// second, reconnecting at once when closed; an E-STOP from the same address arrives
// meanwhile. At every accept the table stays within the limits and the E-STOP gets in.
TEST(HttpAdmission, ThreeHundredSlowClientsNeverKeepANewConnectionOut) {
  const AdmissionLimits l;  // the server's defaults
  Table t;
  std::size_t evicted = 0;
  AdmissionClock::time_point now = kT0;
  for (int i = 0; i < 300; ++i, now += 10ms) {
    const Admission a = t.admit(l, now, "127.0.0.1");
    ASSERT_TRUE(a.accepted()) << "slow client " << i;
    if (a.evict) {
      std::erase_if(t.open, [&](const ConnectionView& c) { return c.id == *a.evict; });
      ++evicted;
    }
    t.add("127.0.0.1", Phase::kReading, now, a.reserved);
    t.open.back().id = 1000 + static_cast<std::uint64_t>(i);
    ASSERT_LE(t.open.size(), l.max_per_peer);
  }
  EXPECT_EQ(evicted, 300 - l.max_per_peer);
  const Admission estop = t.admit(l, now, "127.0.0.1");
  ASSERT_TRUE(estop.accepted());
  ASSERT_TRUE(estop.evict);
  EXPECT_EQ(*estop.evict, 1000u + 300 - l.max_per_peer) << "the oldest slow client makes room";
  EXPECT_FALSE(estop.reserved);
  // From another address there is room without evicting anything.
  const Admission other = t.admit(l, now, "10.1.2.3");
  EXPECT_TRUE(other.accepted());
  EXPECT_FALSE(other.evict);
}

TEST(HttpAdmission, PhaseDeadlinesFollowTheLimits) {
  AdmissionLimits l;
  l.header_timeout = 3s;
  l.idle_timeout = 40s;
  l.linger = 1s;
  EXPECT_EQ(phase_deadline(l, Phase::kReading, kT0), kT0 + 3s);
  EXPECT_EQ(phase_deadline(l, Phase::kIdle, kT0), kT0 + 40s);
  EXPECT_EQ(phase_deadline(l, Phase::kBusy, kT0), kT0 + 40s);
  EXPECT_EQ(phase_deadline(l, Phase::kClosing, kT0), kT0 + 1s);
  EXPECT_STREQ(to_string(Phase::kReading), "reading");
}

}  // namespace
}  // namespace testbed::server
