// Tests robot_client/clock_sync.*: offset and RTT of PING/PONG exchanges and the
// minimum-RTT filter over the last kWindow exchanges.
#include "robot_client/clock_sync.h"

#include <gtest/gtest.h>

#include <cstdint>

namespace testbed::robot {
namespace {

// One exchange as the daemon sees it: the PING leaves at daemon time t1 and takes `up` ns
// to the server, which answers after `hold` ns; the PONG takes `down` ns back. The server
// clock reads `offset` ns more than the daemon's.
struct Exchange {
  std::int64_t t1, t2, t3, t4;
};
Exchange exchange(std::int64_t t1, std::int64_t offset, std::int64_t up, std::int64_t hold,
                  std::int64_t down) {
  const std::int64_t t2 = t1 + up + offset;
  const std::int64_t t3 = t2 + hold;
  const std::int64_t t4 = t3 - offset + down;
  return {t1, t2, t3, t4};
}
void add(ClockSync& c, const Exchange& e) { c.add(e.t1, e.t2, e.t3, e.t4); }

TEST(ClockSync, InvalidAndZeroBeforeAnyExchange) {
  const ClockSync c;
  EXPECT_FALSE(c.valid());
  EXPECT_EQ(c.rtt_ns(), 0);
  EXPECT_EQ(c.offset_ns(), 0);
}

TEST(ClockSync, SymmetricDelaysGiveTheExactOffsetAndRtt) {
  struct Case {
    std::int64_t offset, delay, hold;
  };
  const Case cases[] = {
      {5'000'000'000, 200'000, 50'000},      // server ahead by 5 s
      {-3'141'592'654, 1'000'000, 0},        // server behind
      {0, 40'000, 7'000'000},                // same clock, a slow server
      {1'700'000'000'000'000'000, 250, 10},  // a wall-clock-sized offset
  };
  for (const Case& k : cases) {
    ClockSync c;
    add(c, exchange(123'456'789, k.offset, k.delay, k.hold, k.delay));
    ASSERT_TRUE(c.valid());
    EXPECT_EQ(c.rtt_ns(), 2 * k.delay) << k.offset;  // the server's hold time is not RTT
    EXPECT_EQ(c.offset_ns(), k.offset);
  }
}

TEST(ClockSync, AsymmetricDelaysShiftTheOffsetByHalfTheDifference) {
  ClockSync c;
  add(c, exchange(0, 1'000'000, 300'000, 20'000, 100'000));
  EXPECT_EQ(c.rtt_ns(), 400'000);
  EXPECT_EQ(c.offset_ns(), 1'000'000 + (300'000 - 100'000) / 2);
}

TEST(ClockSync, ANegativeRttFromBadStampsIsClampedToZero) {
  ClockSync c;
  c.add(1000, 5000, 9000, 2000);  // the server claims to have held it longer than the round trip
  EXPECT_EQ(c.rtt_ns(), 0);
}

TEST(ClockSync, MinRttFilterPicksTheLeastDelayedExchange) {
  constexpr std::int64_t kOffset = 2'500'000;
  ClockSync c;
  // Queued exchanges, delayed on one leg only: their offsets are wrong by half the delay.
  const std::int64_t queued[][2] = {{900'000, 100'000}, {100'000, 1'500'000}, {700'000, 90'000},
                                    {100'000, 600'000}, {2'000'000, 100'000}};
  std::int64_t t = 1'000'000'000;
  for (const auto& q : queued) add(c, exchange(t += 100'000'000, kOffset, q[0], 30'000, q[1]));
  // One quiet exchange in the middle of the window.
  add(c, exchange(t += 100'000'000, kOffset, 60'000, 30'000, 60'000));
  for (const auto& q : queued) add(c, exchange(t += 100'000'000, kOffset, q[0], 30'000, q[1]));
  EXPECT_EQ(c.rtt_ns(), 120'000);
  EXPECT_EQ(c.offset_ns(), kOffset);
}

TEST(ClockSync, TheWindowRollsOverOldExchanges) {
  ClockSync c;
  std::int64_t t = 0;
  add(c, exchange(t += 1'000'000, 7'000, 10'000, 0, 10'000));  // the best ever: RTT 20 µs
  // kWindow − 1 worse ones: the best is still in the window.
  for (int i = 0; i < ClockSync::kWindow - 1; ++i)
    add(c, exchange(t += 1'000'000, 9'000, 50'000 + i * 1'000, 0, 50'000 + i * 1'000));
  EXPECT_EQ(c.rtt_ns(), 20'000);
  EXPECT_EQ(c.offset_ns(), 7'000);
  // One more pushes it out; the best of the rest is the oldest remaining (i = 0).
  add(c, exchange(t += 1'000'000, 9'000, 200'000, 0, 200'000));
  EXPECT_EQ(c.rtt_ns(), 100'000);
  EXPECT_EQ(c.offset_ns(), 9'000);
  // The clock moved: a full window of new exchanges shows only the new offset.
  for (int i = 0; i < ClockSync::kWindow; ++i)
    add(c, exchange(t += 1'000'000, -4'000, 80'000 - i * 1'000, 0, 80'000 - i * 1'000));
  EXPECT_EQ(c.rtt_ns(), 2 * (80'000 - (ClockSync::kWindow - 1) * 1'000));
  EXPECT_EQ(c.offset_ns(), -4'000);
}

}  // namespace
}  // namespace testbed::robot
