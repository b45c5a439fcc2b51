// Shared by the tests of robot_client/robot_agent.* (robot_agent_test.cpp,
// robot_agent_modes_test.cpp): the circle_pentagon assignment of agent a1, commands, the
// wire form of reference samples, and the RobotAgentTest fixture (a RobotAgent over a real
// SimDrive, RobotAgent::tick driven directly on simulated time, as the daemon's control loop
// does, and the torques applied to the drive after each tick).
// Everything is inline so each test executable compiles its own copy.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <optional>

#include "control/trajectory.h"
#include "protocol/robot_params.h"
#include "robot_client/robot_agent.h"
#include "robot_client/sim_drive.h"

namespace testbed::robot::test {

using protocol::Mode;
using protocol::StopReason;

inline constexpr int kRate = 100;  // control rate [Hz]
inline constexpr std::uint32_t kExperiment = 1;

inline protocol::WireRobotParams wire(const control::RobotParams& p) { return protocol::to_wire(p); }

// Agent a1 of circle_pentagon: agent 1's plant, following the virtual reference at
// (0.5, 0.8) with smooth compensation, from (0.3, −1.5, 0).
inline protocol::Assign circle_assign(std::uint32_t experiment = kExperiment) {
  protocol::Assign a;
  a.experiment = experiment;
  a.agent = protocol::Name("a1");
  a.leader_is_robot = 0;
  a.lx_off = 0.5, a.ly_off = 0.8;
  a.ly_comp = 2;  // smooth
  a.Ke = 1.5, a.Kz = 10, a.L = 0.05;
  a.control_rate = kRate;
  a.report_rate = 50;
  a.hold_timeout = 0.25, a.stop_timeout = 1.0;
  a.has_sim = 1;
  a.sim_params = wire(control::agent1_params());
  a.start_x = 0.3, a.start_y = -1.5, a.start_theta = 0;
  return a;
}

inline control::FollowerConfig circle_follower() {
  control::FollowerConfig f;
  f.lx_off = 0.5, f.ly_off = 0.8;
  f.ly_comp = control::LyCompMode::kSmooth;
  f.gains = {1.5, 10, 0.05};
  return f;
}

inline Command assign_cmd(const protocol::Assign& a) {
  Command c;
  c.kind = CommandKind::kAssign;
  c.assign = a;
  c.experiment = a.experiment;
  return c;
}
inline Command start_cmd(std::uint32_t experiment, double time_scale = 1) {
  Command c;
  c.kind = CommandKind::kStart;
  c.start.experiment = experiment;
  c.start.start_time_ns = 5'000'000'000;
  c.start.time_scale = time_scale;
  c.experiment = experiment;
  return c;
}
inline Command stop_cmd(std::uint32_t experiment) {
  Command c;
  c.kind = CommandKind::kStop;
  c.experiment = experiment;
  return c;
}
inline Command estop_cmd() {
  Command c;
  c.kind = CommandKind::kEstop;
  return c;
}

// The wire form of a reference sample, with Vd, ωd and their rates as the server fills them.
inline protocol::Reference to_reference(const control::ReferenceSample& s,
                                        std::uint32_t experiment) {
  const control::LeaderInfo li = control::leader_from_reference(s);
  protocol::Reference r;
  r.experiment = experiment;
  r.t = s.t;
  r.p = {s.p.x(), s.p.y()};
  r.dp = {s.dp.x(), s.dp.y()};
  r.ddp = {s.ddp.x(), s.ddp.y()};
  r.d3p = {s.d3p.x(), s.d3p.y()};
  r.vd = li.vd, r.omegad = li.omegad;
  r.vd_dot = li.vd_dot, r.omegad_dot = li.omegad_dot;
  r.vd_ddot = li.vd_ddot, r.omegad_ddot = li.omegad_ddot;
  return r;
}

class RobotAgentTest : public ::testing::Test {
 protected:
  // The daemon's own robot is agent 2 at the origin; ASSIGN replaces both.
  SimDrive drive{SimSetup{control::agent2_params(), {0, 0, 0}, std::nullopt}};
  RobotAgent agent{AgentDefaults{control::agent2_params(), kRate, 50}, drive};
  control::CircleTrajectory circle{0.5, 0.1, 0, 0, 0};
  std::uint32_t seq = 0;

  // One control period, as the daemon's loop runs it.
  TickOutput step(const InputSample& in) {
    const TickOutput out = agent.tick(in);
    drive.apply(out.tau);
    return out;
  }
  // A REFERENCE sampled at the agent's own time, newer than every one before.
  InputSample fresh(std::uint32_t experiment = kExperiment) {
    InputSample in;
    in.kind = InputKind::kReference;
    in.experiment = experiment;
    in.seq = ++seq;
    in.arrival_ns = 1000 + seq;
    in.reference = to_reference(circle.sample(agent.time()), experiment);
    return in;
  }
  TickOutput follow() { return step(fresh()); }
  // Follows the reference for `seconds` of experiment time; returns the last report.
  protocol::State follow_for(double seconds) {
    protocol::State last;
    const long n = std::lround(seconds * kRate);
    for (long i = 0; i < n; ++i) {
      const TickOutput out = follow();
      if (out.report_due) last = out.state;
    }
    return last;
  }
  void assign_and_start(const protocol::Assign& a = circle_assign()) {
    ASSERT_TRUE(agent.handle(assign_cmd(a)));
    ASSERT_TRUE(agent.handle(start_cmd(a.experiment)));
  }
  double speed() const { return std::abs(drive.true_state().v); }
  double turn() const { return std::abs(drive.true_state().omega); }
};

inline bool zero(const control::WheelTorques& t) { return t.right == 0.0 && t.left == 0.0; }
inline double norm(const protocol::State& s) { return std::hypot(s.ex, s.ey); }

}  // namespace testbed::robot::test
