// robot_client/robot_agent.* with a hardware drive: odometry starts at the ASSIGN's start
// pose (where the lab placed the robot), a drive fault means zero torque while the tracking
// error is still reported, and the agent counts fault episodes for the daemon's log.
#include <gtest/gtest.h>

#include "tests/robot_client/robot_agent_test_util.h"

namespace testbed::robot {
namespace {

using namespace test;

// A hardware drive the test scripts: wheel displacements, speeds and faults.
class ScriptedDrive final : public Drive {
 public:
  void apply(const control::WheelTorques& tau) override { last = tau; }
  DriveReading read(double) override {
    DriveReading r = next;
    next.wheels = {};
    return r;
  }
  DriveReading coast(double) override { return ++coasts, DriveReading{}; }
  std::string describe(DriveStatus s) const override {
    return s == DriveStatus::kSilent       ? "no encoder frame for more than 50 ms"
           : s == DriveStatus::kPortClosed ? "serial port closed"
                                           : "";
  }
  DriveReading next;
  control::WheelTorques last;
  int coasts = 0;
};

struct HardwareAgent : ::testing::Test {
  ScriptedDrive drive;
  RobotAgent agent{AgentDefaults{control::agent1_params(), kRate, 50}, drive};
  control::CircleTrajectory circle{0.5, 0.1, 0, 0, 0};
  std::uint32_t seq = 0;

  InputSample fresh() {
    InputSample in;
    in.kind = InputKind::kReference;
    in.experiment = kExperiment;
    in.seq = ++seq;
    in.reference = to_reference(circle.sample(agent.time()), kExperiment);
    return in;
  }
  protocol::State report() {
    for (;;) {
      const TickOutput out = agent.tick(fresh());
      drive.apply(out.tau);
      if (out.report_due) return out.state;
    }
  }
};

TEST_F(HardwareAgent, AfterAStallTheEncodersTellWhereItWent) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  ASSERT_TRUE(agent.handle(start_cmd(kExperiment)));
  const protocol::State before = report();
  ASSERT_TRUE(agent.resync(agent.tick_deadline_ns() + 1'000'000'000));  // a 1 s stall
  drive.next.wheels = {0.05, 0.05};  // where it rolled meanwhile, in the next read
  const protocol::State after = report();
  EXPECT_GE(drive.coasts, kRate - 1) << "the periods it missed";
  EXPECT_NEAR(std::hypot(after.x - before.x, after.y - before.y), 0.05, 1e-9)
      << "coasting a real drive moves nothing";
  EXPECT_EQ(after.has_true_pose, 0);
}

TEST_F(HardwareAgent, OdometryStartsAtTheAssignedStartPose) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));  // from (0.3, −1.5, 0)
  ASSERT_TRUE(agent.handle(start_cmd(kExperiment)));
  drive.next.wheels = {0.01, 0.01};  // 1 cm straight ahead
  const protocol::State s = report();
  EXPECT_NEAR(s.x, 0.31, 1e-12);
  EXPECT_NEAR(s.y, -1.5, 1e-12);
  EXPECT_NEAR(s.theta, 0.0, 1e-12);
  EXPECT_EQ(s.has_true_pose, 0);
}

TEST_F(HardwareAgent, ANewExperimentStartsOdometryAgain) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign(1))));
  ASSERT_TRUE(agent.handle(start_cmd(1)));
  drive.next.wheels = {0.5, 0.5};
  report();
  protocol::Assign second = circle_assign(2);
  second.start_x = -1, second.start_y = 2, second.start_theta = 1.0;
  ASSERT_TRUE(agent.handle(assign_cmd(second)));
  ASSERT_TRUE(agent.handle(start_cmd(2)));
  const protocol::State s = report();
  EXPECT_NEAR(s.x, -1.0, 1e-12);
  EXPECT_NEAR(s.y, 2.0, 1e-12);
  EXPECT_NEAR(s.theta, 1.0, 1e-12);
}

TEST_F(HardwareAgent, AKeptPoseWithoutAStartPose) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign(1))));
  ASSERT_TRUE(agent.handle(start_cmd(1)));
  drive.next.wheels = {0.2, 0.2};
  report();
  protocol::Assign second = circle_assign(2);
  second.has_sim = 0;  // no start pose: odometry goes on from where it is
  ASSERT_TRUE(agent.handle(assign_cmd(second)));
  ASSERT_TRUE(agent.handle(start_cmd(2)));
  EXPECT_NEAR(report().x, 0.5, 1e-12);
}

TEST_F(HardwareAgent, AFaultIsZeroTorqueWithTheErrorStillReported) {
  ASSERT_TRUE(agent.handle(assign_cmd(circle_assign())));
  ASSERT_TRUE(agent.handle(start_cmd(kExperiment)));
  const protocol::State ok = report();
  EXPECT_FALSE(zero({ok.tau_r, ok.tau_l}));
  EXPECT_FALSE(agent.drive_fault());
  EXPECT_EQ(agent.drive_faults(), 0u);

  drive.next.status = DriveStatus::kSilent;
  for (int k = 0; k < 30; ++k) {
    const TickOutput out = agent.tick(fresh());
    EXPECT_TRUE(zero(out.tau)) << "tick " << k;
    if (out.report_due) {
      EXPECT_EQ(out.state.tau_r, 0.0);
      EXPECT_EQ(out.state.u1, 0.0);
      EXPECT_GT(std::hypot(out.state.ex, out.state.ey), 0.1) << "e is not hidden by the fault";
      EXPECT_EQ(out.state.mode, Mode::kFault) << "the fault is reported in STATE";
    }
  }
  EXPECT_EQ(agent.mode(), Mode::kRunning) << "the experiment's mode goes on under the fault";
  EXPECT_TRUE(agent.drive_fault());
  EXPECT_EQ(agent.drive_fault_reason(), "no encoder frame for more than 50 ms");
  EXPECT_EQ(agent.drive_faults(), 1u);
  drive.next.status = DriveStatus::kPortClosed;  // the reason changes: the same episode
  agent.tick(fresh());
  EXPECT_EQ(agent.drive_fault_reason(), "serial port closed");
  EXPECT_EQ(agent.drive_faults(), 1u);

  drive.next.status = DriveStatus::kOk;
  EXPECT_FALSE(zero(agent.tick(fresh()).tau));
  EXPECT_FALSE(agent.drive_fault());
  for (int k = 0; k < 30; ++k) {
    if (const TickOutput out = agent.tick(fresh()); out.report_due) {
      EXPECT_EQ(out.state.mode, Mode::kRunning) << "back from the fault";
    }
  }
  drive.next.status = DriveStatus::kSilent;
  agent.tick(fresh());
  EXPECT_EQ(agent.drive_faults(), 2u);
}

}  // namespace
}  // namespace testbed::robot
