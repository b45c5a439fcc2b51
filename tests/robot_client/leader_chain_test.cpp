// A leader chain live without processes against offline (issue 12.4, docs/control.md
// Finding 5): RobotAgents over SimDrives on one simulated clock, each follower given its
// leader's STATE as the server relays it (tests/robot_client/leader_chain_harness.h), against
// sim::Simulator on the same scenario: a line reference, a1 following it, a(i) following a(i−1).
#include <gtest/gtest.h>

#include <cstdio>

#include "tests/robot_client/leader_chain_harness.h"

namespace testbed::robot {
namespace {

using namespace test;

constexpr double kDuration = 20;  // [s]
constexpr double kHop = 0.0005;   // STATE → server → follower [s]: the order measured on loopback

struct Pair {
  ChainResult offline, live;
};

Pair run(int n, int rate, int log, LiveCadence cadence) {
  const scenario::Scenario sc = chain_scenario(n, rate, log, kDuration);
  Pair p{run_offline(sc), {}};
  LiveChain live(sc, cadence);
  EXPECT_TRUE(live.ok());
  p.live = live.run();
  std::printf("%d agents, %d Hz, latency %.4g s, report %d Hz, wait %d: offline peak |e| %.4g m, "
              "live %.4g m (a%zu at %.2f s), last %.3g m\n",
              n, rate, cadence.latency, cadence.report_rate, cadence.wait, p.offline.peak,
              p.live.peak, p.live.peak_agent + 1, p.live.peak_t, p.live.final_max);
  return p;
}

// The daemon's cadence: reports at the rate the server assigns a robot leader (every tick),
// and a follower that waits for its leader's state of its tick (RobotDaemon::await_leader).
LiveCadence daemon_cadence(int control_rate, double latency = kHop) {
  return {latency, control_rate, true};
}

// The tolerance stated in docs/control.md: the live peak |e| within 5 % + 1 cm of offline's,
// and converged as offline is at the end.
void expect_like_offline(const Pair& p) {
  EXPECT_LE(p.live.peak, 1.05 * p.offline.peak + 0.01);
  EXPECT_LT(p.live.final_max, 1e-4);
}

TEST(LeaderChain, WithoutLatencyTheAgentsAreTheOfflineSimulator) {
  const Pair p = run(10, 20, 10, {0.0, 20, false});
  EXPECT_NEAR(p.live.peak, p.offline.peak, 1e-9);
  for (std::size_t i = 0; i < p.offline.peak_by_agent.size(); ++i)
    EXPECT_NEAR(p.live.peak_by_agent[i], p.offline.peak_by_agent[i], 1e-6) << "a" << i + 1;
}

// The cause: a follower that ticks with its leader has the leader's state of the tick before
// (or two before, at a 50 Hz report rate), and the lag grows geometrically along the chain.
TEST(LeaderChain, OneTickOfLeaderLagDivergesAlongTheChain) {
  const Pair slow = run(50, 20, 10, {kHop, 20, false});
  EXPECT_LT(slow.offline.peak, 0.5);
  // Far past the offline peak; bounded only because the robots fault (zero torque) once
  // the law asks for more than 100 g (kLawAccelBound), about 75 m in here.
  EXPECT_GT(slow.live.peak, 50 * slow.offline.peak);
  const Pair fast = run(50, 100, 50, {kHop, 50, false});  // the old report rate at 100 Hz
  EXPECT_GT(fast.live.peak, 10 * fast.offline.peak);
  const Pair short_chain = run(5, 20, 10, {kHop, 20, false});  // short chains hide it
  EXPECT_LT(short_chain.live.peak, 1.05 * short_chain.offline.peak);
}

TEST(LeaderChain, FiftyAgentsAt20HzFollowLikeOffline) { expect_like_offline(run(50, 20, 10, daemon_cadence(20))); }

TEST(LeaderChain, FiftyAgentsAt100HzFollowLikeOffline) {
  expect_like_offline(run(50, 100, 50, daemon_cadence(100)));
}

TEST(LeaderChain, TwoHundredAgentsAt20HzFollowLikeOffline) {
  expect_like_offline(run(200, 20, 10, daemon_cadence(20, 0.0002)));
}

// What remains: hops slower than the wait allows (50 × 10 ms > 4 periods of 50 ms) leave the
// end of the chain a tick behind its leaders, and it diverges again; the server's divergence
// monitor (server/divergence.h) stops such an experiment. Hops of 2 ms (100 ms for the chain)
// fit: the tail computes up to two periods late, on its leader's state of the same tick.
TEST(LeaderChain, HopsSlowerThanTheWaitLeaveTheTailOfTheChainDiverging) {
  expect_like_offline(run(50, 20, 10, daemon_cadence(20, 0.002)));
  const Pair p = run(50, 20, 10, daemon_cadence(20, 0.010));
  EXPECT_GT(p.live.peak, 10 * p.offline.peak);
}

}  // namespace
}  // namespace testbed::robot
