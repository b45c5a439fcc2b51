// Tests robot_client/robot_agent.* after faults (issue 12, items 1, 2, 8): a robot coming
// back from a timeout stop or a stall of its process rejoins its slot within its motion
// limits (mode `rejoining`); a stall resynchronises its clock at once and the error it
// reports is its true one; a law that produces absurd inputs faults the robot. Simulated
// time: RobotAgent::tick driven directly over a real SimDrive (robot_agent_test_util.h).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "control/motion_limits.h"
#include "tests/robot_client/robot_agent_test_util.h"

namespace testbed::robot {
namespace {

using namespace test;

class RejoinTest : public RobotAgentTest {
 protected:
  // The peaks of the true plant's motion over the ticks stepped through run().
  struct Peaks {
    double v = 0, omega = 0, a = 0, alpha = 0;
    bool rejoining_seen = false;
    double last_e = 0;
  };
  // Follows fresh references for `seconds`, recording the plant's peaks.
  Peaks run(double seconds) {
    Peaks p;
    const long n = std::lround(seconds * kRate);
    double v0 = drive.true_state().v, w0 = drive.true_state().omega;
    for (long i = 0; i < n; ++i) {
      const TickOutput out = follow();
      const control::RobotState& s = drive.true_state();
      p.v = std::max(p.v, std::abs(s.v));
      p.omega = std::max(p.omega, std::abs(s.omega));
      p.a = std::max(p.a, std::abs(s.v - v0) * kRate);
      p.alpha = std::max(p.alpha, std::abs(s.omega - w0) * kRate);
      v0 = s.v, w0 = s.omega;
      if (out.report_due) {
        p.rejoining_seen |= out.state.mode == Mode::kRejoining;
        p.last_e = norm(out.state);
      }
    }
    return p;
  }
  // Feeds the last reference taken for `seconds`: the server fell silent.
  void silent_for(double seconds) {
    const InputSample last = fresh();
    const long n = std::lround(seconds * kRate);
    for (long i = 0; i < n; ++i) step(last);
  }
};

TEST_F(RejoinTest, AnUninterruptedRunNeverRejoinsAndIsUnlimited) {
  assign_and_start();
  const Peaks p = run(30);
  EXPECT_FALSE(p.rejoining_seen);
  EXPECT_FALSE(agent.rejoining());
  EXPECT_LT(p.last_e, 1e-6);
}

TEST_F(RejoinTest, BackFromATimeoutStopFarFromItsSlotRejoinsWithinTheLimits) {
  assign_and_start();
  run(20);
  silent_for(3.0);  // the server stalled 3 s: the robot stopped on its timeout
  ASSERT_EQ(agent.mode(), Mode::kStopped);
  ASSERT_EQ(agent.stop_reason(), StopReason::kTimeout);
  ASSERT_LT(speed(), 0.01);

  // The slot moved on about 1.3 m; the law alone rushes after it (issue 12 item 1:
  // 1.95 m/s measured live). Rejoining: within the robot's limits.
  const control::RobotParams lim = control::agent1_params();
  const Peaks p = run(1.0);
  EXPECT_TRUE(p.rejoining_seen);
  const Peaks q = run(29.0);
  EXPECT_LE(std::max(p.v, q.v), lim.max_speed + 1e-6);
  EXPECT_LE(std::max(p.a, q.a), lim.max_accel * 1.05);
  EXPECT_LE(std::max(p.omega, q.omega), lim.max_omega + 1e-6);
  EXPECT_LE(std::max(p.alpha, q.alpha), lim.max_alpha * 1.05);
  // and it does rejoin: running, on its slot.
  EXPECT_FALSE(agent.rejoining());
  EXPECT_EQ(agent.reported_mode(), Mode::kRunning);
  EXPECT_LT(q.last_e, 1e-3);
}

TEST_F(RejoinTest, TheLimitsAreTheRobotsOwn) {
  protocol::Assign a = circle_assign();
  control::RobotParams slow = control::agent1_params();
  slow.max_speed = 0.7, slow.max_accel = 0.2;
  a.sim_params = protocol::to_wire(slow);
  assign_and_start(a);
  run(20);
  silent_for(3.0);
  const Peaks p = run(40);
  EXPECT_TRUE(p.rejoining_seen);
  EXPECT_LE(p.v, 0.7 + 1e-6);
  EXPECT_LE(p.a, 0.2 * 1.05);
  EXPECT_LT(p.last_e, 1e-3);
}

TEST_F(RejoinTest, AStallResynchronisesAtOnceAndTheTrueErrorIsReported) {
  assign_and_start();
  run(20);
  const double before = agent.time();
  // The process was stopped 3 s (SIGSTOP): the loop wakes 3 s past its next deadline.
  const std::int64_t now = agent.tick_deadline_ns() + 3'000'000'000;
  ASSERT_TRUE(agent.resync(now));
  EXPECT_NEAR(agent.time(), before + 3.0, 1.0 / kRate + 1e-9);
  EXPECT_GE(agent.tick_deadline_ns(), now);
  EXPECT_LE(agent.tick_deadline_ns(), now + 1'000'000'000 / kRate);

  // Its plant coasted through the stall under zero torque (v decays as e^{−η t / m}: about
  // 0.75 m in 3 s); its slot went on at 0.5 m/s, 1.5 m. The first report says so (issue 12
  // item 2: it said |e| = 0, 1.4 m off).
  const control::RobotState s0 = drive.true_state();
  protocol::State first;
  for (int i = 0; i < kRate && first.t == 0; ++i)
    if (const TickOutput out = follow(); out.report_due) first = out.state;
  EXPECT_NEAR(first.t, before + 3.0, 0.05);
  const double coasted = std::hypot(drive.true_state().x - s0.x, drive.true_state().y - s0.y);
  EXPECT_GT(coasted, 0.6);
  EXPECT_LT(coasted, 0.9);
  EXPECT_GT(norm(first), 0.5);
  EXPECT_EQ(first.mode, Mode::kRejoining);
  const Peaks p = run(30);
  EXPECT_LE(p.v, control::agent1_params().max_speed + 1e-6);
  EXPECT_LT(p.last_e, 1e-3);
}

TEST_F(RejoinTest, StoppedOnATimeoutItReportsHowFarItIsFromItsSlot) {
  assign_and_start();
  run(20);
  const InputSample last = fresh();
  protocol::State st;
  for (int i = 0; i < 3 * kRate; ++i)
    if (const TickOutput out = step(last); out.report_due) st = out.state;
  ASSERT_EQ(st.mode, Mode::kStopped);
  // At rest; its slot, extrapolated from the last reference, 1.5 m on less the metre it
  // travelled holding and stopping (it said 0 before).
  EXPECT_GT(norm(st), 0.8);
}

TEST_F(RejoinTest, ResyncIsRefusedWhenNotStartedOrNotBehind) {
  EXPECT_FALSE(agent.resync(10'000'000'000));
  assign_and_start();
  EXPECT_FALSE(agent.resync(1));  // before t = 0
  run(1);
  EXPECT_FALSE(agent.resync(agent.tick_deadline_ns() - 1));
}

TEST_F(RejoinTest, ALaterStartRejoinsAndAnOnTimeStartDoesNot) {
  protocol::Assign a = circle_assign();
  ASSERT_TRUE(agent.handle(assign_cmd(a)));
  Command late = start_cmd(a.experiment);
  late.now_ns = late.start.start_time_ns + 10'000'000'000;  // a daemon back mid-run
  ASSERT_TRUE(agent.handle(late));
  EXPECT_NEAR(agent.time(), 10.0, 0.011);
  const Peaks p = run(2);
  EXPECT_TRUE(p.rejoining_seen);
  EXPECT_LE(p.v, control::agent1_params().max_speed + 1e-6);
}

// ---- a law that gives absurd inputs (issue 12 item 8) ---------------------------------

TEST_F(RejoinTest, AnAbsurdLeaderFaultsTheRobotWithZeroTorqueUntilTheNextAssign) {
  assign_and_start();
  run(5);
  InputSample absurd = fresh();
  absurd.reference.p = {1e200, -1e200};
  TickOutput out = step(absurd);
  EXPECT_TRUE(agent.law_fault()) << "e = " << out.state.ex;
  EXPECT_EQ(agent.reported_mode(), Mode::kFault);
  EXPECT_TRUE(zero(out.tau));
  // Latched: sane data again does not drive it.
  for (int i = 0; i < kRate; ++i) {
    out = follow();
    EXPECT_TRUE(zero(out.tau));
    if (out.report_due) {
      EXPECT_EQ(out.state.mode, Mode::kFault);
      EXPECT_TRUE(std::isfinite(out.state.u1) && std::isfinite(out.state.tau_r));
    }
  }
  EXPECT_NE(agent.law_fault_reason().find("control law"), std::string::npos);
  // A new ASSIGN clears it.
  assign_and_start(circle_assign(kExperiment + 1));
  EXPECT_FALSE(agent.law_fault());
}

TEST_F(RejoinTest, ALawThatOverflowsFaultsTheRobot) {
  assign_and_start();
  run(1);
  InputSample bad = fresh();  // finite, but its squares are not: the law gives inf or NaN
  bad.reference.p = {1e300, 1e300};
  bad.reference.dp = {1e300, -1e300};
  bad.reference.vd = 1e300;
  const TickOutput out = step(bad);
  EXPECT_TRUE(agent.law_fault());
  EXPECT_TRUE(zero(out.tau));
}

}  // namespace
}  // namespace testbed::robot
