// The control loop over real serial IO, in one process and on simulated time: RobotAgent
// ticks a SerialDrive whose port is the pty of a BoardEmulator, stepped 1 ms at a time. The
// paper's circle experiment (agent a1) converges on quantised encoders as with SimDrive,
// and every injected fault leads to zero torque, a reported fault, and recovery.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "robot_client/board_emulator.h"
#include "robot_client/serial_drive.h"
#include "tests/robot_client/robot_agent_test_util.h"
#include "tests/robot_client/serial_test_util.h"

namespace testbed::robot {
namespace {

using protocol::Mode;
using test::wait_until;

// Agent a1 of scenarios/experiment_circle.json: agent 1 from (0, −0.6, 90°), offset
// (0.30, 0.35), smooth compensation, following the circle Vd = 0.04 m/s, ωd = 0.04 rad/s.
protocol::Assign experiment_a1() {
  protocol::Assign a = test::circle_assign();
  a.lx_off = 0.30, a.ly_off = 0.35;
  a.start_x = 0, a.start_y = -0.6, a.start_theta = std::numbers::pi / 2;
  return a;
}

class Loop {
 public:
  explicit Loop(const std::string& link, const BoardConfig& extra = {})
      : board_cfg_(board_config(link, extra)),
        board(board_cfg_),
        drive(drive_config(board.device(), &ms)),
        agent(AgentDefaults{drive_params(), test::kRate, 50}, drive) {}

  long ms = 0;  // board time [ms], also the drive's clock
  BoardConfig board_cfg_;
  BoardEmulator board;
  SerialDrive drive;
  RobotAgent agent;
  control::CircleTrajectory circle{0.04, 0.04, 0, 0, 0};
  std::uint32_t seq = 0;
  protocol::State last;

  static control::RobotParams drive_params() {
    control::RobotParams p = control::agent1_params();
    p.max_torque = 12.0;
    return p;
  }
  static BoardConfig board_config(const std::string& link, const BoardConfig& extra) {
    BoardConfig c = extra;
    c.params = drive_params();
    c.hardware = {4096, 0.001};
    c.start = {0, -0.6, std::numbers::pi / 2};
    c.link = link;
    return c;
  }
  static SerialDriveConfig drive_config(const std::string& path, const long* ms) {
    SerialDriveConfig c;
    c.clock = [ms] { return static_cast<double>(*ms) * 1e-3; };
    c.path = path;
    c.params = drive_params();
    c.hardware = {4096, 0.001};
    return c;
  }

  void start() {
    ASSERT_TRUE(agent.handle(test::assign_cmd(experiment_a1())));
    ASSERT_TRUE(agent.handle(test::start_cmd(test::kExperiment)));
  }
  // One control period: the board runs 10 ms, the frames reach the drive, the agent ticks,
  // its COMMAND reaches the board. The waits are for bytes in flight through the pty.
  TickOutput period() {
    for (int k = 0; k < 10; ++k) board.step(static_cast<double>(++ms) * 1e-3);
    sync_frames();
    InputSample in;
    in.kind = InputKind::kReference;
    in.experiment = test::kExperiment;
    in.seq = ++seq;
    in.reference = test::to_reference(circle.sample(agent.time()), test::kExperiment);
    const std::uint64_t opens = drive.stats().opens;
    const TickOutput out = agent.tick(in);
    if (drive.stats().opens != opens) rebase();
    drive.apply(out.tau);
    sync_commands();
    if (out.report_due) last = out.state;
    return out;
  }
  void run(double seconds) {
    for (long i = std::lround(seconds * test::kRate); i > 0; --i) period();
  }
  double error() const { return std::hypot(last.ex, last.ey); }
  double odometry_drift() const {
    return std::hypot(last.x - board.state().x, last.y - board.state().y);
  }

 private:
  std::uint64_t seen() const {
    const auto& s = drive.stats();
    return s.encoder_frames + s.info_frames + s.bad_frames;
  }
  std::uint64_t written() const { return board.stats().frames_sent + board.stats().info_sent; }
  // Frames written before the drive's latest (re)open may or may not be flushed by it.
  void rebase() { seen_base_ = seen(), written_base_ = written(); }
  void sync_frames() {
    if (!drive.port_open() || !board.plugged()) return;
    ASSERT_TRUE(wait_until([&] {
      drive.poll();
      return seen() - seen_base_ >= written() - written_base_ || !drive.port_open();
    }));
  }
  void sync_commands() {
    if (!drive.port_open() || !board.plugged() || board.fault_active(BoardFault::kStall)) return;
    ASSERT_TRUE(wait_until([&] {
      board.receive(board.time());
      return board.last_command().seq == drive.stats().last_command_seq;
    }));
  }
  std::uint64_t seen_base_ = 0, written_base_ = 0;
};

TEST(SerialLoop, TheCircleExperimentConvergesOnQuantisedEncoders) {
  test::TempDir dir("serial_loop");
  Loop loop(dir.file("board"));
  loop.start();
  loop.run(40.0);
  EXPECT_EQ(loop.agent.mode(), Mode::kRunning);
  EXPECT_FALSE(loop.agent.drive_fault()) << loop.agent.drive_fault_reason();
  EXPECT_LE(loop.agent.drive_faults(), 1u) << "only the start-up wait for the board";
  EXPECT_LT(loop.error(), 0.02);
  double worst = 0;
  for (int k = 0; k < 500; ++k) {  // 40 to 45 s
    loop.period();
    worst = std::max(worst, loop.error());
  }
  EXPECT_LT(worst, 0.02);
  EXPECT_LT(loop.odometry_drift(), 0.01) << "4096 ticks/rev: odometry follows the true pose";
  EXPECT_EQ(loop.drive.stats().bad_frames, 0u);
  EXPECT_EQ(loop.drive.stats().lost_frames, 0u);
  std::printf(
      "a1 on the emulated board: |e| = %.4f m at 40 s, max %.4f m over 40..45 s, odometry drift "
      "%.4f m\n",
      std::hypot(loop.last.ex, loop.last.ey), worst, loop.odometry_drift());
}

TEST(SerialLoop, ZetaMakesOdometryDriftWithoutAFix) {
  test::TempDir dir("serial_loop_zeta");
  BoardConfig extra;
  extra.zeta = 2e-6;  // per 5 ms frame: 0.4 mm/s on each wheel
  Loop loop(dir.file("board"), extra);
  loop.start();
  loop.run(20.0);
  EXPECT_GT(loop.odometry_drift(), 0.005);
  EXPECT_LT(loop.error(), 0.02) << "the controller tracks its (drifting) estimate";
}

struct FaultCase {
  BoardFault kind;
  double duration;           // [s]
  const char* reason;        // a part of the drive's fault reason
  int max_reaction_periods;  // from the fault's start to zero torque at the board
};

class SerialLoopFault : public ::testing::TestWithParam<FaultCase> {};

TEST_P(SerialLoopFault, ZeroTorqueAFaultAndRecovery) {
  const FaultCase c = GetParam();
  test::TempDir dir("serial_loop_fault");
  Loop loop(dir.file("board"));
  loop.start();
  loop.run(20.0);
  ASSERT_FALSE(loop.agent.drive_fault());
  ASSERT_LT(loop.error(), 0.05);
  const std::uint32_t faults = loop.agent.drive_faults();
  loop.board.inject(c.kind, loop.board.time(), c.duration);

  // Zero torque reaches the motors within a few periods: the drive's own verdict (disabled
  // COMMANDs) or the board's watchdog, whichever comes first.
  int reaction = -1;
  for (int k = 1; k <= 30 && reaction < 0; ++k) {
    loop.period();
    const auto tau = loop.board.torque();
    if (tau.right == 0.0 && tau.left == 0.0) reaction = k;
  }
  ASSERT_GT(reaction, 0);
  EXPECT_LE(reaction, c.max_reaction_periods);
  bool saw_fault = false, zero_while_faulted = true;
  const double fault_end = c.duration + 0.05;
  for (long k = std::lround(fault_end * test::kRate) - reaction; k > 0; --k) {
    const TickOutput out = loop.period();
    if (loop.agent.drive_fault()) {
      saw_fault = true;
      if (loop.board.fault_active(c.kind) &&
          loop.agent.drive_fault_reason().find(c.reason) == std::string::npos)
        ADD_FAILURE() << loop.agent.drive_fault_reason();
      zero_while_faulted = zero_while_faulted && out.tau.right == 0.0 && out.tau.left == 0.0;
    }
  }
  EXPECT_TRUE(saw_fault);
  EXPECT_TRUE(zero_while_faulted);
  EXPECT_EQ(loop.agent.drive_faults(), faults + 1) << "one fault episode";
  // The robot coasted; once the port is back the controller takes over again.
  int recovered = -1;
  for (int k = 1; k <= 300 && recovered < 0; ++k) {
    loop.period();
    if (!loop.agent.drive_fault() && loop.board.enabled()) recovered = k;
  }
  ASSERT_GT(recovered, 0) << loop.agent.drive_fault_reason();
  loop.run(15.0);
  EXPECT_FALSE(loop.agent.drive_fault());
  EXPECT_LT(loop.error(), 0.02);
  EXPECT_LT(loop.odometry_drift(), 0.01) << "counts were kept across the fault";
  std::printf(
      "%s %.1f s: zero torque after %d periods, recovered %d periods after the end, |e| %.4f m 15 "
      "s later\n",
      to_string(c.kind), c.duration, reaction, recovered, loop.error());
}

INSTANTIATE_TEST_SUITE_P(
    EachFault, SerialLoopFault,
    ::testing::Values(FaultCase{BoardFault::kSilence, 1.0, "no encoder frame", 7},
                      FaultCase{BoardFault::kBurst, 1.0, "burst of bad frames", 4},
                      FaultCase{BoardFault::kStall, 2.0, "no encoder frame", 12},
                      FaultCase{BoardFault::kUnplug, 1.0, "serial port closed", 12}),
    [](const auto& info) { return std::string(to_string(info.param.kind)); });

}  // namespace
}  // namespace testbed::robot
