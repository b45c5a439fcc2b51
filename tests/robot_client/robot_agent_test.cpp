// Tests robot_client/robot_agent.*: the control law against a real SimDrive, timeouts and
// the STATE report, all on simulated time (RobotAgent::tick is driven directly, as the
// daemon's control loop does, and the torques applied to the drive after each tick). The
// mode machine is in robot_agent_modes_test.cpp; the shared fixture in robot_agent_test_util.h.
#include "robot_client/robot_agent.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include "control/trajectory.h"
#include "tests/robot_client/robot_agent_test_util.h"

namespace testbed::robot {
namespace {

using namespace test;  // the shared assignment, commands and fixture: robot_agent_test_util.h

// ---- following -----------------------------------------------------------------------

TEST_F(RobotAgentTest, FollowingTheCircleReferenceConverges) {
  assign_and_start();
  const protocol::State early = follow_for(1.0);
  const protocol::State late = follow_for(29.0);
  EXPECT_GT(norm(early), 0.05);
  EXPECT_LT(norm(late), 1e-6) << "e = (" << late.ex << ", " << late.ey << ")";
  EXPECT_EQ(late.mode, Mode::kRunning);
  EXPECT_NEAR(agent.time(), 30.0, 1e-9);
  // On the circle of radius 5 − 0.8 (less the share of L): moving at about Vd (R/5).
  EXPECT_NEAR(drive.true_state().omega, 0.1, 1e-3);
}

TEST_F(RobotAgentTest, InputsOfAnotherExperimentOrKindAreIgnored) {
  assign_and_start();
  protocol::LeaderState ls;
  ls.experiment = kExperiment, ls.leader_id = 0, ls.t = 0;
  ls.x = 1, ls.y = 1, ls.v = 0.5, ls.omega = 0.1;
  for (int i = 0; i < 50; ++i) {
    InputSample in;
    if (i % 2) {
      in = fresh(kExperiment + 1);  // another experiment's reference
    } else {
      in.kind = InputKind::kLeader;  // a leader's state, but this agent follows the reference
      in.experiment = kExperiment;
      in.seq = ++seq;
      in.leader = ls;
      in.leader.t = agent.time();
    }
    const TickOutput out = step(in);
    EXPECT_TRUE(zero(out.tau)) << "tick " << i;
    if (out.report_due) {
      EXPECT_EQ(out.state.input_seq, 0u);
      EXPECT_EQ(out.state.ex, 0.0);
    }
  }
  EXPECT_NE(agent.mode(), Mode::kHolding);
  // The reference of its own experiment is used at once.
  const InputSample mine = fresh();
  TickOutput out = step(mine);
  EXPECT_FALSE(zero(out.tau));
  if (!out.report_due) out = follow();
  EXPECT_GE(out.state.input_seq, mine.seq);
}

TEST_F(RobotAgentTest, AFollowerOfARobotTakesOnlyItsLeadersState) {
  protocol::Assign a = circle_assign();
  a.leader_is_robot = 1;
  a.leader_id = 7;
  a.leader_name = protocol::Name("leader");
  assign_and_start(a);
  auto leader_input = [&](std::uint32_t leader_id) {
    InputSample in;
    in.kind = InputKind::kLeader;
    in.experiment = kExperiment;
    in.seq = ++seq;
    const control::ReferenceSample s = circle.sample(agent.time());
    in.leader.experiment = kExperiment;
    in.leader.leader_id = leader_id;
    in.leader.t = agent.time();
    in.leader.x = s.p.x(), in.leader.y = s.p.y(), in.leader.theta = 0.1 * agent.time();
    in.leader.v = 0.5, in.leader.omega = 0.1;
    return in;
  };
  for (int i = 0; i < 30; ++i) {
    const InputSample in = i % 2 ? leader_input(8) : fresh();  // another robot; the reference
    EXPECT_TRUE(zero(step(in).tau)) << "tick " << i;
  }
  const InputSample mine = leader_input(7);
  EXPECT_FALSE(zero(step(mine).tau));
  protocol::State last;
  std::uint32_t last_seq = 0;
  for (int i = 0; i < 30 * kRate; ++i) {
    const InputSample in = leader_input(7);
    const TickOutput out = step(in);
    if (out.report_due) last = out.state, last_seq = in.seq;
  }
  EXPECT_EQ(last.mode, Mode::kRunning);
  EXPECT_EQ(last.input_seq, last_seq);
  EXPECT_LT(norm(last), 1e-6);
}

// ---- timeouts ------------------------------------------------------------------------

TEST_F(RobotAgentTest, SilentLeaderHoldsThenStopsToRestThenResumes) {
  assign_and_start();
  follow_for(5.0);
  const InputSample last = fresh();
  step(last);
  ASSERT_EQ(agent.mode(), Mode::kRunning);
  ASSERT_GT(speed(), 0.3);

  std::optional<double> holding_from, stopped_at;
  while (!stopped_at) {
    ASSERT_LT(agent.time(), last.t() + 2) << "never stopped";
    const double age = agent.time() - last.t();
    const TickOutput out = step(last);
    if (age < 0.25 - 1e-9) {
      EXPECT_EQ(agent.mode(), Mode::kRunning) << "age " << age;
    } else if (age > 0.25 + 1e-9 && age < 1.0 - 1e-9) {
      EXPECT_EQ(agent.mode(), Mode::kHolding) << "age " << age;
    }
    if (agent.mode() == Mode::kHolding) {
      if (!holding_from) holding_from = age;
      // Still computing: extrapolating the last sample keeps the robot on its circle.
      EXPECT_FALSE(zero(out.tau));
      if (out.report_due) {
        EXPECT_EQ(out.state.mode, Mode::kHolding);
        EXPECT_EQ(out.state.input_seq, last.seq);
        EXPECT_NEAR(out.state.input_age, age, 1e-9);
        EXPECT_LT(norm(out.state), 1e-3);
      }
    }
    if (agent.mode() == Mode::kStopped) stopped_at = age;
  }
  ASSERT_TRUE(holding_from);
  EXPECT_NEAR(*holding_from, 0.25, 0.011);
  EXPECT_NEAR(*stopped_at, 1.0, 0.011);
  EXPECT_EQ(agent.stop_reason(), StopReason::kTimeout);

  // The controlled stop: at rest within 0.5 s, and it stays stopped while the input is stale.
  const double t_stop = agent.time();
  while (agent.time() < t_stop + 0.5 - 1e-9) {
    const TickOutput out = step(last);
    EXPECT_EQ(agent.mode(), Mode::kStopped);
    if (out.report_due) {
      EXPECT_EQ(out.state.stop_reason, StopReason::kTimeout);
    }
  }
  EXPECT_LT(speed(), 0.01);
  EXPECT_LT(turn(), 0.01);

  // Fresh input again: running, and following.
  const TickOutput resumed = follow();
  EXPECT_EQ(agent.mode(), Mode::kRunning);
  EXPECT_EQ(agent.stop_reason(), StopReason::kNone);
  EXPECT_FALSE(zero(resumed.tau));
  follow_for(1.0);
  EXPECT_EQ(agent.mode(), Mode::kRunning);
  EXPECT_GT(speed(), 0.1);
}

TEST_F(RobotAgentTest, NoInputAtAllAfterStartStopsOnTheTimeout) {
  assign_and_start();
  for (int i = 0; i < 100; ++i) EXPECT_TRUE(zero(step(InputSample{}).tau));
  EXPECT_NE(agent.mode(), Mode::kStopped);
  for (int i = 0; i < 2; ++i) step(InputSample{});
  EXPECT_EQ(agent.mode(), Mode::kStopped);
  EXPECT_EQ(agent.stop_reason(), StopReason::kTimeout);
}

// ---- STATE reports -------------------------------------------------------------------

TEST_F(RobotAgentTest, ReportsAreDueEveryControlRateOverReportRateTicks) {
  // Idle: a slow heartbeat, control_rate / 5.
  std::vector<int> idle;
  for (int i = 0; i < 100; ++i)
    if (step(InputSample{}).report_due) idle.push_back(i);
  ASSERT_GE(idle.size(), 4u);
  for (std::size_t i = 1; i < idle.size(); ++i) EXPECT_EQ(idle[i] - idle[i - 1], kRate / 5);

  for (const int report_rate : {50, 10, 100}) {
    protocol::Assign a = circle_assign(static_cast<std::uint32_t>(report_rate));
    a.report_rate = static_cast<std::uint16_t>(report_rate);
    assign_and_start(a);
    std::vector<int> due;
    for (int i = 0; i < 200; ++i) {
      InputSample in = fresh(a.experiment);
      if (step(in).report_due) due.push_back(i);
    }
    ASSERT_GE(due.size(), 2u) << report_rate;
    EXPECT_LE(due.front(), kRate / report_rate) << report_rate;
    for (std::size_t i = 1; i < due.size(); ++i)
      EXPECT_EQ(due[i] - due[i - 1], kRate / report_rate) << report_rate;
  }
}

TEST_F(RobotAgentTest, ReportCarriesTimeModePoseErrorInputsAndAcceleration) {
  assign_and_start();
  follow_for(0.5);
  const control::RobotParams p = control::agent1_params();
  int checked = 0;
  for (int i = 0; i < 20; ++i) {
    const double t = agent.time();
    const InputSample in = fresh();
    const TickOutput out = step(in);
    if (!out.report_due) continue;
    ++checked;
    const protocol::State& st = out.state;
    EXPECT_EQ(st.experiment, kExperiment);
    EXPECT_EQ(st.t, t);
    EXPECT_EQ(st.ticks, static_cast<std::uint32_t>(std::lround(t * kRate)));
    EXPECT_EQ(st.mode, Mode::kRunning);
    EXPECT_EQ(st.stop_reason, StopReason::kNone);
    // Ideal sensors and a fix every period: the pose used is the plant's, read this tick.
    const control::RobotState& truth = drive.true_state();
    ASSERT_EQ(st.has_true_pose, 1);
    EXPECT_EQ(st.true_x, truth.x);
    EXPECT_EQ(st.true_y, truth.y);
    EXPECT_EQ(st.true_theta, truth.theta);
    EXPECT_EQ(st.x, truth.x);
    EXPECT_EQ(st.y, truth.y);
    EXPECT_EQ(st.theta, truth.theta);
    EXPECT_EQ(st.v, truth.v);
    EXPECT_EQ(st.omega, truth.omega);
    // e, u, τ are the law's at this pose and this reference sample.
    const control::ControlOutput law = control::compute_control(
        p, circle_follower(), {st.x, st.y, st.theta, st.v, st.omega},
        control::leader_from_reference(circle.sample(t)));
    EXPECT_NEAR(st.ex, law.e.x(), 1e-12);
    EXPECT_NEAR(st.ey, law.e.y(), 1e-12);
    EXPECT_NEAR(st.u1, law.u.u1, 1e-9 * (1 + std::abs(law.u.u1)));
    EXPECT_NEAR(st.u2, law.u.u2, 1e-9 * (1 + std::abs(law.u.u2)));
    EXPECT_NEAR(st.tau_r, law.tau.right, 1e-9 * (1 + std::abs(law.tau.right)));
    EXPECT_NEAR(st.tau_l, law.tau.left, 1e-9 * (1 + std::abs(law.tau.left)));
    EXPECT_EQ(st.tau_r, out.tau.right);
    EXPECT_EQ(st.tau_l, out.tau.left);
    // v̇ = (−η v + u1) / m with the experiment's plant (agent 1, not the daemon's agent 2).
    EXPECT_NEAR(st.v_dot, (-p.eta * st.v + st.u1) / p.m, 1e-12);
    EXPECT_NEAR(st.omega_dot, (-p.gamma * st.omega + st.u2) / p.J, 1e-12);
    EXPECT_EQ(st.input_seq, in.seq);
    EXPECT_EQ(st.input_arrival_ns, in.arrival_ns);
    EXPECT_EQ(st.input_age, 0.0);
  }
  EXPECT_EQ(checked, 10);
}

TEST_F(RobotAgentTest, ReportsOfANewExperimentCarryNoInputOfTheLastOne) {
  assign_and_start();
  follow_for(3.0);
  ASSERT_TRUE(agent.handle(stop_cmd(kExperiment)));
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign(kExperiment + 1))));
  // Assigned (and then started) but no input of the new experiment yet.
  for (const bool started : {false, true}) {
    if (started) {
      ASSERT_TRUE(agent.handle(start_cmd(kExperiment + 1)));
    }
    int reports = 0;
    for (int i = 0; i < 40; ++i) {
      const TickOutput out = step(InputSample{});
      if (!out.report_due) continue;
      ++reports;
      EXPECT_EQ(out.state.experiment, kExperiment + 1);
      EXPECT_EQ(out.state.input_seq, 0u) << "started " << started;
      EXPECT_EQ(out.state.input_arrival_ns, 0) << "started " << started;
      EXPECT_EQ(out.state.input_age, 0.0) << "started " << started;
    }
    EXPECT_GT(reports, 0);
  }
}

TEST_F(RobotAgentTest, ReportCarriesTheClockAndLoopFigures) {
  assign_and_start();
  agent.set_clock(420'000, -1'234'567);
  agent.count_overrun();
  agent.count_overrun();
  agent.note_exec_time(12.5);
  agent.note_exec_time(3.0);
  TickOutput out = follow();
  if (!out.report_due) out = follow();
  ASSERT_TRUE(out.report_due);
  EXPECT_EQ(out.state.rtt_ns, 420'000);
  EXPECT_EQ(out.state.clock_offset_ns, -1'234'567);
  EXPECT_EQ(out.state.overruns, 2u);
  EXPECT_EQ(out.state.exec_time_max_us, 12.5);
  // The maximum is per report interval.
  out = follow();
  if (!out.report_due) out = follow();
  ASSERT_TRUE(out.report_due);
  EXPECT_EQ(out.state.exec_time_max_us, 0.0);
}

}  // namespace
}  // namespace testbed::robot
