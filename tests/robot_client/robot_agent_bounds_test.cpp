// A daemon takes an ASSIGN only within the bounds a scenario has (docs/scenarios.md,
// "Bounds"), whoever sent it: out-of-range timeouts (issue 12, item 3), rates the wire or a
// robot cannot carry (item 7), absurd gains, offsets or robot parameters (item 8) are
// refused with the ACK status that says which, and change nothing.
#include <gtest/gtest.h>

#include <climits>

#include "robot_client/robot_agent.h"
#include "scenario/scenario.h"
#include "tests/robot_client/robot_agent_test_util.h"

namespace testbed::robot::test {
namespace {

using protocol::AckStatus;

TEST_F(RobotAgentTest, AssignOutOfBoundsIsRefusedWithItsReason) {
  struct Case {
    const char* what;
    void (*edit)(protocol::Assign&);
    AckStatus why;
  };
  const Case cases[] = {
      // (12.3) with stop_timeout 1e300 a robot went on driving, "holding", its server frozen
      {"stop_timeout 1e300", [](protocol::Assign& a) { a.stop_timeout = 1e300; },
       AckStatus::kBadTimeouts},
      {"both 1e300", [](protocol::Assign& a) { a.hold_timeout = a.stop_timeout = 1e300; },
       AckStatus::kBadTimeouts},
      {"stop_timeout 2.5", [](protocol::Assign& a) { a.stop_timeout = 2.5; },
       AckStatus::kBadTimeouts},
      {"hold_timeout 1.5", [](protocol::Assign& a) { a.hold_timeout = 1.5, a.stop_timeout = 2; },
       AckStatus::kBadTimeouts},
      {"hold_timeout 0", [](protocol::Assign& a) { a.hold_timeout = 0; }, AckStatus::kBadTimeouts},
      {"hold > stop", [](protocol::Assign& a) { a.hold_timeout = 0.8, a.stop_timeout = 0.5; },
       AckStatus::kBadTimeouts},
      // (12.7) u16 carries up to 65 535 Hz; a robot's loop does not
      {"control_rate 10001", [](protocol::Assign& a) { a.control_rate = 10001; },
       AckStatus::kBadRate},
      {"control_rate 65535", [](protocol::Assign& a) { a.control_rate = 65535; },
       AckStatus::kBadRate},
      {"control_rate 0", [](protocol::Assign& a) { a.control_rate = 0; }, AckStatus::kBadRate},
      {"report above control", [](protocol::Assign& a) { a.report_rate = kRate + 1; },
       AckStatus::kBadRate},
      // (12.8) finite but absurd
      {"Ke 1e300", [](protocol::Assign& a) { a.Ke = 1e300; }, AckStatus::kBadLaw},
      {"Kz 1e300", [](protocol::Assign& a) { a.Kz = 1e300; }, AckStatus::kBadLaw},
      {"L 1e-300", [](protocol::Assign& a) { a.L = 1e-300; }, AckStatus::kBadLaw},
      {"sim m 1e300", [](protocol::Assign& a) { a.sim_params.m = 1e300; }, AckStatus::kBadRobot},
      {"sim r 1e-300", [](protocol::Assign& a) { a.sim_params.r = 1e-300; }, AckStatus::kBadRobot},
      // (12.9) a u32 the daemon would read as a negative int
      {"ticks_per_rev 4294967295",
       [](protocol::Assign& a) { a.has_odometry = 1, a.ticks_per_rev = 4294967295u; },
       AckStatus::kBadRobot},
      {"fix_every 2^31", [](protocol::Assign& a) { a.has_odometry = 1, a.fix_every = 2147483648u; },
       AckStatus::kBadRobot},
  };
  for (const Case& c : cases) {
    protocol::Assign a = circle_assign(7);
    c.edit(a);
    EXPECT_FALSE(agent.handle(assign_cmd(a))) << c.what;
    EXPECT_EQ(agent.refusal(), c.why) << c.what;
    EXPECT_EQ(agent.mode(), Mode::kIdle) << c.what;
    EXPECT_EQ(agent.experiment(), 0u) << c.what;
    EXPECT_EQ(drive.true_state().x, 0.0) << c.what << ": the plant was moved";
  }
  // The bounds themselves are taken.
  protocol::Assign edge = circle_assign(7);
  edge.hold_timeout = scenario::kMaxHoldTimeout, edge.stop_timeout = scenario::kMaxStopTimeout;
  edge.control_rate = scenario::kMaxControlRate, edge.report_rate = scenario::kMaxControlRate;
  edge.has_odometry = 1, edge.ticks_per_rev = INT_MAX, edge.fix_every = INT_MAX;
  EXPECT_TRUE(agent.handle(assign_cmd(edge)));
  EXPECT_EQ(agent.control_rate(), scenario::kMaxControlRate);
}

TEST_F(RobotAgentTest, AStartItCannotTakeIsRefusedWithoutAReason) {
  EXPECT_FALSE(agent.handle(start_cmd(kExperiment)));  // nothing assigned
  EXPECT_EQ(agent.refusal(), AckStatus::kRefused);
}

}  // namespace
}  // namespace testbed::robot::test
