// SimDrive behind Drive and Simulation: coasting is a period under zero torque, the true
// pose is the plant's, a reset places a new plant at rest.
#include "robot_client/sim_drive.h"

#include <gtest/gtest.h>

#include <cmath>

namespace testbed::robot {
namespace {

constexpr double kDt = 0.01;  // [s]

SimSetup setup() { return {control::agent2_params(), {1.0, 2.0, 0.5}, std::nullopt}; }

// A drive that has been pushed forward for a while.
SimDrive moving() {
  SimDrive d(setup());
  for (int k = 0; k < 50; ++k) {
    d.apply({0.5, 0.3});
    d.read(kDt);
  }
  return d;
}

TEST(SimDrive, CoastIsOnePeriodUnderZeroTorque) {
  SimDrive coasting = moving(), braked = moving(), pushed = moving();
  coasting.apply({0.5, 0.3});  // coast ignores the torque in force
  const DriveReading c = coasting.coast(kDt);
  braked.apply({});
  const DriveReading b = braked.read(kDt);
  pushed.apply({0.5, 0.3});
  const DriveReading p = pushed.read(kDt);
  EXPECT_EQ(c.wheels.right, b.wheels.right);
  EXPECT_EQ(c.wheels.left, b.wheels.left);
  EXPECT_EQ(c.v, b.v);
  EXPECT_GT(c.wheels.right, 0.0) << "it rolls on";
  EXPECT_LT(c.v, p.v) << "friction, no drive";
  EXPECT_EQ(c.status, DriveStatus::kOk);
}

TEST(SimDrive, TruePoseIsThePlants) {
  const SimDrive d = moving();
  const control::RobotState& s = d.true_state();
  EXPECT_EQ(d.true_pose().x, s.x);
  EXPECT_EQ(d.true_pose().y, s.y);
  EXPECT_EQ(d.true_pose().theta, s.theta);
  EXPECT_GT(std::hypot(s.x - 1.0, s.y - 2.0), 0.01) << "it moved";
}

TEST(SimDrive, ResetPlacesANewPlantAtRest) {
  SimDrive d = moving();
  Simulation& sim = d;
  sim.reset({control::agent1_params(), {-3.0, 4.0, 1.0}, std::nullopt});
  EXPECT_EQ(sim.true_pose().x, -3.0);
  EXPECT_EQ(sim.true_pose().y, 4.0);
  EXPECT_EQ(sim.true_pose().theta, 1.0);
  EXPECT_EQ(d.read(0).v, 0.0);
  EXPECT_EQ(d.describe(DriveStatus::kOk), "");
}

}  // namespace
}  // namespace testbed::robot
