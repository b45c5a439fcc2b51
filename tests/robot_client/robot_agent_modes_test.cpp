// Tests robot_client/robot_agent.*: the mode machine (idle, ASSIGN, START and resends,
// hardware drives, STOP, ESTOP) on simulated time. Following, timeouts and the STATE report
// are in robot_agent_test.cpp; the shared fixture is in robot_agent_test_util.h.
#include <gtest/gtest.h>

#include <cstdint>

#include "robot_client/robot_agent.h"
#include "tests/robot_client/robot_agent_test_util.h"

namespace testbed::robot {
namespace {

using namespace test;  // the shared assignment, commands and fixture: robot_agent_test_util.h

// A drive that is not simulated (hardware): it takes no experiment plant and no time scale.
class HardwareDrive final : public Drive {
 public:
  void apply(const control::WheelTorques& tau) override { last = tau; }
  DriveReading read(double) override { return {}; }
  DriveReading coast(double) override { return {}; }
  std::string describe(DriveStatus) const override { return {}; }
  control::WheelTorques last;
};

// ---- idle, ASSIGN --------------------------------------------------------------------

TEST_F(RobotAgentTest, IdleAppliesZeroTorqueWhateverTheInput) {
  EXPECT_EQ(agent.mode(), Mode::kIdle);
  EXPECT_EQ(agent.experiment(), 0u);
  for (int i = 0; i < 50; ++i) {
    const TickOutput out = step(i % 2 ? InputSample{} : fresh());
    EXPECT_TRUE(zero(out.tau)) << "tick " << i;
    EXPECT_EQ(agent.mode(), Mode::kIdle);
    if (out.report_due) {
      EXPECT_EQ(out.state.mode, Mode::kIdle);
      EXPECT_EQ(out.state.experiment, 0u);
    }
  }
  EXPECT_EQ(drive.true_state().x, 0.0);
  EXPECT_EQ(speed(), 0.0);
}

TEST_F(RobotAgentTest, AssignTakesTheExperimentAndMovesTheSimPlantToItsStart) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  EXPECT_EQ(agent.mode(), Mode::kAssigned);
  EXPECT_EQ(agent.stop_reason(), StopReason::kNone);
  EXPECT_EQ(agent.experiment(), kExperiment);
  EXPECT_EQ(agent.control_rate(), kRate);
  EXPECT_EQ(drive.true_state().x, 0.3);
  EXPECT_EQ(drive.true_state().y, -1.5);
  EXPECT_EQ(drive.true_state().theta, 0.0);
  // Assigned, not started: zero torque even with a fresh reference; the plant stays put.
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(zero(follow().tau));
  EXPECT_EQ(agent.mode(), Mode::kAssigned);
  EXPECT_EQ(drive.true_state().x, 0.3);
  EXPECT_EQ(drive.true_state().y, -1.5);
}

TEST_F(RobotAgentTest, AssignWithBadParametersIsRefusedAndChangesNothing) {
  struct Case {
    const char* what;
    void (*edit)(protocol::Assign&);
  };
  const Case cases[] = {
      {"Ke 0", [](protocol::Assign& a) { a.Ke = 0; }},
      {"Kz < 0", [](protocol::Assign& a) { a.Kz = -1; }},
      {"L 0", [](protocol::Assign& a) { a.L = 0; }},
      {"smooth with Lxoff 0", [](protocol::Assign& a) { a.lx_off = 0; }},
      {"smooth with Lxoff 0.9", [](protocol::Assign& a) { a.lx_off = 0.9; }},
      {"smooth with Lxoff 1.2", [](protocol::Assign& a) { a.lx_off = 1.2; }},
      {"Lxoff < 0", [](protocol::Assign& a) { a.ly_comp = 0, a.lx_off = -0.1; }},
      {"ly_comp byte 3", [](protocol::Assign& a) { a.ly_comp = 3; }},
      {"ly_comp byte 7", [](protocol::Assign& a) { a.ly_comp = 7; }},
      {"exact with ly_derivatives", [](protocol::Assign& a) { a.ly_comp = 1, a.ly_derivatives = 1; }},
      {"control_rate 0", [](protocol::Assign& a) { a.control_rate = 0; }},
      {"report_rate 0", [](protocol::Assign& a) { a.report_rate = 0; }},
      {"sim mass 0", [](protocol::Assign& a) { a.sim_params.m = 0; }},
      {"sim l < 0", [](protocol::Assign& a) { a.sim_params.l = -0.2; }},
  };
  for (const Case& c : cases) {
    protocol::Assign a = circle_assign(7);
    c.edit(a);
    EXPECT_FALSE(agent.handle(assign_cmd(a))) << c.what;
    EXPECT_EQ(agent.mode(), Mode::kIdle) << c.what;
    EXPECT_EQ(agent.experiment(), 0u) << c.what;
    EXPECT_EQ(drive.true_state().x, 0.0) << c.what << ": the plant was moved";
    EXPECT_EQ(drive.true_state().y, 0.0) << c.what << ": the plant was moved";
  }
  // The unedited assignment is fine, and a bad one after it does not disturb it.
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign(7))));
  protocol::Assign bad = circle_assign(8);
  bad.ly_comp = 7;
  EXPECT_FALSE(agent.handle(assign_cmd(bad)));
  EXPECT_EQ(agent.mode(), Mode::kAssigned);
  EXPECT_EQ(agent.experiment(), 7u);
  EXPECT_TRUE(agent.handle(start_cmd(7)));
}

// ---- START and resends ---------------------------------------------------------------

TEST_F(RobotAgentTest, StartRunsAndResetsTimeToZero) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  for (int i = 0; i < 37; ++i) step(InputSample{});
  EXPECT_DOUBLE_EQ(agent.time(), 0.37);  // ticks since ASSIGN
  ASSERT_TRUE(agent.handle(start_cmd(kExperiment)));
  EXPECT_EQ(agent.mode(), Mode::kRunning);
  EXPECT_EQ(agent.stop_reason(), StopReason::kNone);
  EXPECT_EQ(agent.time(), 0.0);
  EXPECT_EQ(agent.time_scale(), 1.0);
  const TickOutput first = follow();
  EXPECT_FALSE(zero(first.tau));
  EXPECT_DOUBLE_EQ(agent.time(), 0.01);
}

TEST_F(RobotAgentTest, StartIsRefusedWithoutItsAssignment) {
  EXPECT_FALSE(agent.handle(start_cmd(kExperiment)));  // nothing assigned
  EXPECT_FALSE(agent.handle(start_cmd(0)));
  EXPECT_EQ(agent.mode(), Mode::kIdle);
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  EXPECT_FALSE(agent.handle(start_cmd(kExperiment + 1)));  // another experiment
  EXPECT_EQ(agent.mode(), Mode::kAssigned);
}

TEST_F(RobotAgentTest, ResentAssignAndStartOfTheSameExperimentAreNoOps) {
  assign_and_start();
  follow_for(2.0);
  const double t = agent.time();
  const control::RobotState before = drive.true_state();
  EXPECT_TRUE(agent.handle(assign_cmd(circle_assign())));
  EXPECT_EQ(agent.mode(), Mode::kRunning);
  EXPECT_EQ(agent.time(), t);
  EXPECT_EQ(drive.true_state().x, before.x) << "a resent ASSIGN moved the plant back";
  EXPECT_EQ(drive.true_state().v, before.v);
  EXPECT_TRUE(agent.handle(start_cmd(kExperiment)));
  EXPECT_EQ(agent.mode(), Mode::kRunning);
  EXPECT_EQ(agent.time(), t);
  follow();
  EXPECT_DOUBLE_EQ(agent.time(), t + 0.01);
}

TEST_F(RobotAgentTest, TimeScaleIsTakenBySimulatedDrives) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  ASSERT_TRUE(agent.handle(start_cmd(kExperiment, 4.0)));
  EXPECT_EQ(agent.time_scale(), 4.0);
  EXPECT_EQ(agent.mode(), Mode::kRunning);
}

TEST(RobotAgentHardware, StartWithATimeScaleIsRefusedOnHardware) {
  HardwareDrive hw;
  RobotAgent agent(AgentDefaults{control::agent2_params(), kRate, 50}, hw);
  // The sim block of the ASSIGN does not apply to hardware: the robot keeps its own plant.
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  EXPECT_EQ(agent.mode(), Mode::kAssigned);
  EXPECT_FALSE(agent.handle(start_cmd(kExperiment, 2.0)));
  EXPECT_FALSE(agent.handle(start_cmd(kExperiment, 0.5)));
  EXPECT_EQ(agent.mode(), Mode::kAssigned);
  EXPECT_EQ(agent.time_scale(), 1.0);
  EXPECT_TRUE(agent.handle(start_cmd(kExperiment, 1.0)));
  EXPECT_EQ(agent.mode(), Mode::kRunning);
  // Hardware reports no true pose.
  for (int i = 0; i < 10; ++i) {
    const TickOutput out = agent.tick(InputSample{});
    if (out.report_due) {
      EXPECT_EQ(out.state.has_true_pose, 0);
    }
  }
}

// ---- STOP, ESTOP ---------------------------------------------------------------------

TEST_F(RobotAgentTest, StopCommandStopsToRestAndFreshInputDoesNotResume) {
  assign_and_start();
  follow_for(3.0);
  ASSERT_GT(speed(), 0.3);
  EXPECT_TRUE(agent.handle(stop_cmd(kExperiment)));
  EXPECT_EQ(agent.mode(), Mode::kStopped);
  EXPECT_EQ(agent.stop_reason(), StopReason::kCommand);
  const TickOutput braking = follow();
  EXPECT_FALSE(zero(braking.tau));  // a controlled stop, not a coast
  EXPECT_LT(braking.tau.right + braking.tau.left, 0.0);  // against the forward motion
  for (int i = 0; i < 2 * kRate; ++i) {
    const TickOutput out = follow();
    EXPECT_EQ(agent.mode(), Mode::kStopped);
    if (out.report_due) {
      EXPECT_EQ(out.state.mode, Mode::kStopped);
      EXPECT_EQ(out.state.stop_reason, StopReason::kCommand);
    }
    if (i == kRate / 2) {
      EXPECT_LT(speed(), 0.01);
      EXPECT_LT(turn(), 0.01);
    }
  }
  EXPECT_LT(speed(), 1e-4);
}

TEST_F(RobotAgentTest, StopBeforeStartGoesBackToIdle) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  EXPECT_TRUE(agent.handle(stop_cmd(kExperiment)));
  EXPECT_EQ(agent.mode(), Mode::kIdle);
  EXPECT_TRUE(zero(follow().tau));
}

TEST_F(RobotAgentTest, EstopZeroesTorqueAndOnlyANewAssignLeavesIt) {
  assign_and_start();
  follow_for(3.0);
  EXPECT_TRUE(agent.handle(estop_cmd()));
  EXPECT_EQ(agent.mode(), Mode::kEstopped);
  EXPECT_EQ(agent.stop_reason(), StopReason::kEstop);
  for (int i = 0; i < kRate; ++i) {
    const TickOutput out = follow();
    EXPECT_TRUE(zero(out.tau)) << "tick " << i;
    if (out.report_due) {
      EXPECT_EQ(out.state.mode, Mode::kEstopped);
    }
  }
  EXPECT_FALSE(agent.handle(start_cmd(kExperiment)));
  EXPECT_EQ(agent.mode(), Mode::kEstopped);
  EXPECT_TRUE(agent.handle(stop_cmd(kExperiment)));  // acknowledged, still estopped
  EXPECT_EQ(agent.mode(), Mode::kEstopped);
  EXPECT_TRUE(zero(follow().tau));

  const std::uint32_t next = kExperiment + 1;
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign(next))));
  EXPECT_EQ(agent.mode(), Mode::kAssigned);
  EXPECT_EQ(agent.stop_reason(), StopReason::kNone);
  EXPECT_EQ(drive.true_state().x, 0.3);  // back at the start pose
  ASSERT_TRUE(agent.handle(start_cmd(next)));
  EXPECT_EQ(agent.mode(), Mode::kRunning);
  EXPECT_FALSE(zero(step(fresh(next)).tau));
}

}  // namespace
}  // namespace testbed::robot
