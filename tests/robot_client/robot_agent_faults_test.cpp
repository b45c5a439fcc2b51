// Tests robot_client/robot_agent.* under faults (issue 6): a START handled after its t = 0
// (resent over a lossy link, or to a daemon that rejoins a running experiment) starts at
// the experiment's time; an ASSIGN of the experiment being played changes only whom the
// agent follows (the leader_loss "reference" policy), keeping its plant, clock and mode.
// On simulated time; the shared fixture is in robot_agent_test_util.h.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <optional>

#include "robot_client/robot_agent.h"
#include "tests/robot_client/robot_agent_test_util.h"

namespace testbed::robot {
namespace {

using namespace test;

constexpr std::int64_t kStartNs = 5'000'000'000;  // start_cmd's t = 0 (daemon clock)

Command late_start(double seconds_late, double time_scale = 1) {
  Command c = start_cmd(kExperiment, time_scale);
  c.now_ns = kStartNs + static_cast<std::int64_t>(seconds_late * 1e9);
  return c;
}

// ---- a late START ----------------------------------------------------------------------

TEST_F(RobotAgentTest, AStartOnTimeBeginsAtZero) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  Command c = start_cmd(kExperiment);
  c.now_ns = kStartNs - 50'000'000;  // 50 ms ahead of t = 0, as the server sends it
  ASSERT_TRUE(agent.handle(c));
  EXPECT_EQ(agent.time(), 0.0);
  EXPECT_EQ(agent.tick_deadline_ns(), kStartNs);
}

TEST_F(RobotAgentTest, ALateStartBeginsAtTheExperimentsTime) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  ASSERT_TRUE(agent.handle(late_start(2.505)));
  EXPECT_NEAR(agent.time(), 2.51, 1e-12);  // the first tick due from now
  EXPECT_EQ(agent.tick_deadline_ns(), kStartNs + 2'510'000'000);
  // At time scale 10, 0.25 s of wall time late is 2.5 s of experiment time.
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign(kExperiment + 1))));
  Command c = late_start(0.25, 10);
  c.start.experiment = c.experiment = kExperiment + 1;
  ASSERT_TRUE(agent.handle(c));
  EXPECT_NEAR(agent.time(), 2.5, 1e-12);
  EXPECT_EQ(agent.tick_deadline_ns(), kStartNs + 250'000'000);
}

TEST_F(RobotAgentTest, ALateStartFollowsTheReferenceOfNowNotOfZero) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  ASSERT_TRUE(agent.handle(late_start(20.0)));
  const protocol::State s = follow_for(20.0);
  EXPECT_LT(norm(s), 1e-3);
  EXPECT_EQ(s.mode, Mode::kRunning);
  EXPECT_NEAR(s.t, 40.0, 0.011);
}

TEST_F(RobotAgentTest, ALateStartGivesTheFirstDataStopTimeoutToCome) {
  // Ages count from the START, not from t = 0: a daemon that joins at t = 30 s is not
  // stopped at once for having had no data since t = 0.
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  ASSERT_TRUE(agent.handle(late_start(30.0)));
  for (int i = 0; i < 100; ++i) step(InputSample{});
  EXPECT_EQ(agent.mode(), Mode::kRunning);
  for (int i = 0; i < 2; ++i) step(InputSample{});
  EXPECT_EQ(agent.mode(), Mode::kStopped);
  EXPECT_EQ(agent.stop_reason(), StopReason::kTimeout);
  follow();
  EXPECT_EQ(agent.mode(), Mode::kRunning);
}

// ---- a slow link ----------------------------------------------------------------------

TEST_F(RobotAgentTest, ASlowLinkIsFollowedAndItsStreamStoppingStillStopsTheRobot) {
  // Every sample 0.6 s old when it arrives (a robot leader two 30 ms hops away at time
  // scale 10): older than hold_timeout, yet the robot follows, extrapolating.
  assign_and_start();
  auto late = [&](double latency) {
    InputSample in = fresh();
    in.reference = to_reference(circle.sample(agent.time() - latency), kExperiment);
    return in;
  };
  protocol::State s;
  for (int i = 0; i < 30 * kRate; ++i)
    if (const TickOutput out = step(late(0.6)); out.report_due) s = out.state;
  EXPECT_EQ(s.mode, Mode::kRunning);
  EXPECT_NEAR(s.input_age, 0.6, 1e-9);
  EXPECT_LT(norm(s), 1e-6);
  // The stream stops: holding hold_timeout after the last sample came, stopped
  // stop_timeout after it (not stop_timeout after the sample's own time).
  const InputSample last = late(0.6);
  step(last);
  const double t_last = agent.time();
  std::optional<double> holding, stopped;
  while (!stopped && agent.time() < t_last + 3) {
    step(last);
    if (agent.mode() == Mode::kHolding && !holding) holding = agent.time() - t_last;
    if (agent.mode() == Mode::kStopped) stopped = agent.time() - t_last;
  }
  ASSERT_TRUE(holding && stopped);
  EXPECT_NEAR(*holding, 0.25, 0.011);
  EXPECT_NEAR(*stopped, 1.0, 0.011);
}

TEST_F(RobotAgentTest, DataOlderThanTwiceTheStopTimeoutStopsTheRobotEvenWhileItFlows) {
  // The latency allowed for is stop_timeout at most: a link that delivers 2.5 s old data
  // (a queue that grows without bound) is not followed.
  assign_and_start();
  for (int i = 0; i < 5 * kRate; ++i) {
    InputSample in = fresh();
    in.reference = to_reference(circle.sample(agent.time() - 2.5), kExperiment);
    step(in);
  }
  EXPECT_EQ(agent.mode(), Mode::kStopped);
  EXPECT_EQ(agent.stop_reason(), StopReason::kTimeout);
}

// ---- an ASSIGN that changes the leader -------------------------------------------------

protocol::Assign follow_robot(std::uint32_t leader_id, double lx_off, double ly_off) {
  protocol::Assign a = circle_assign();
  a.leader_is_robot = 1;
  a.leader_id = leader_id;
  a.leader_name = protocol::Name("a0");
  a.lx_off = lx_off, a.ly_off = ly_off;
  return a;
}

TEST_F(RobotAgentTest, AnAssignOfThePlayedExperimentChangesOnlyWhomItFollows) {
  assign_and_start(follow_robot(7, 0.5, -0.4));
  follow_for(2.0);  // references only: not usable, so it stops on the timeout
  ASSERT_EQ(agent.mode(), Mode::kStopped);
  // Its leader is lost: the server switches it to the reference with composed offsets.
  protocol::Assign to_reference = circle_assign();
  to_reference.lx_off = 1.05, to_reference.ly_off = 0.4, to_reference.ly_comp = 1;  // exact
  const double t = agent.time();
  const control::RobotState before = drive.true_state();
  ASSERT_TRUE(agent.handle(assign_cmd(to_reference)));
  EXPECT_FALSE(agent.follows_robot());
  EXPECT_EQ(agent.time(), t) << "the clock went back";
  EXPECT_EQ(drive.true_state().x, before.x) << "the plant was moved to the start";
  EXPECT_EQ(drive.true_state().y, before.y);
  EXPECT_EQ(agent.mode(), Mode::kStopped);  // the mode stays until data says otherwise
  const protocol::State s = follow_for(30.0);
  EXPECT_EQ(s.mode, Mode::kRunning);
  EXPECT_LT(norm(s), 1e-3);
  // And back to its robot leader: references no longer count, and without its leader's
  // data it brakes to a controlled stop.
  const std::uint32_t last_reference = seq;
  const double v0 = speed();
  ASSERT_GT(v0, 0.3);
  ASSERT_TRUE(agent.handle(assign_cmd(follow_robot(7, 0.5, -0.4))));
  EXPECT_TRUE(agent.follows_robot());
  protocol::State r;
  for (int i = 0; i < 50; ++i)
    if (const TickOutput out = follow(); out.report_due) r = out.state;
  EXPECT_LE(r.input_seq, last_reference);
  EXPECT_LT(speed(), 0.1 * v0);
}

TEST_F(RobotAgentTest, SwitchingLeaderGivesTheNewLeadersDataStopTimeoutToCome) {
  assign_and_start();
  follow_for(5.0);
  ASSERT_TRUE(agent.handle(assign_cmd(follow_robot(7, 0.5, -0.4))));
  for (int i = 0; i < 100; ++i) step(InputSample{});
  EXPECT_NE(agent.mode(), Mode::kStopped);
  for (int i = 0; i < 2; ++i) step(InputSample{});
  EXPECT_EQ(agent.mode(), Mode::kStopped);
  EXPECT_EQ(agent.stop_reason(), StopReason::kTimeout);
}

TEST_F(RobotAgentTest, AChangeOfLeaderWithABadLawIsRefusedAndKeepsTheOldOne) {
  assign_and_start();
  follow_for(2.0);
  protocol::Assign bad = follow_robot(7, 1.2, 0);  // smooth with Lxoff 1.2: outside its fit
  EXPECT_FALSE(agent.handle(assign_cmd(bad)));
  EXPECT_FALSE(agent.follows_robot());
  EXPECT_EQ(agent.mode(), Mode::kRunning);
  EXPECT_LT(norm(follow_for(10.0)), 0.05);
}

}  // namespace
}  // namespace testbed::robot
