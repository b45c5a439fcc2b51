// robot_client/board_emulator.*: the board emulator on its pty, driven by a raw host port
// on board time passed in: the watchdog, INFO, the plant under commands, quantised counts
// with ζ, and the injected faults.
#include "robot_client/board_emulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "robot_client/serial_port.h"
#include "tests/robot_client/serial_test_util.h"

namespace testbed::robot {
namespace {

using namespace serial;
using test::wait_until;

BoardConfig agent1_board() {
  BoardConfig c;
  const RobotFile f = *builtin_hardware_robot("agent1");
  c.params = f.params;
  c.hardware = *f.hardware;
  return c;
}

// The host end: a SerialPort on the emulator's device, with a frame splitter.
class Host {
 public:
  explicit Host(BoardEmulator& b) : board_(b) {
    const std::string err = port_.open(b.device(), 115200);
    if (!err.empty()) throw std::runtime_error(err);
  }
  void send(const Frame& f, std::uint16_t crc_xor = 0) {
    const WireFrame w = encode(f, crc_xor);
    ASSERT_EQ(port_.write(w.view()).bytes, w.size);
  }
  // Sends a COMMAND and waits until the board took it (bounded).
  void command(std::int16_t right, std::int16_t left, bool enable = true) {
    const std::uint64_t before = board_.stats().commands;
    send(CommandFrame{++seq_, static_cast<std::uint8_t>(enable ? kFlagEnable : 0), right, left});
    ASSERT_TRUE(wait_until([&] {
      board_.receive(board_.time());
      return board_.stats().commands == before + 1;
    }));
  }
  // Everything the board sent so far that decodes, and the count of bad frames.
  std::vector<Frame> frames() {
    std::array<std::uint8_t, 512> buf;
    for (PortIo io; (io = port_.read(buf)).bytes > 0;)
      splitter_.feed({buf.data(), io.bytes}, [&](const DecodedFrame& d) {
        if (d.ok())
          got_.push_back(d.frame);
        else
          ++bad_;
      });
    return got_;
  }
  std::vector<EncoderFrame> encoders() {
    std::vector<EncoderFrame> out;
    for (const Frame& f : frames())
      if (const auto* e = std::get_if<EncoderFrame>(&f)) out.push_back(*e);
    return out;
  }
  // Waits until `n` frames (good or bad) arrived in all.
  bool wait_frames(std::size_t n) {
    return wait_until([&] { return frames().size() + bad_ >= n; });
  }
  std::size_t bad() const { return bad_; }
  SerialPort& port() { return port_; }

 private:
  BoardEmulator& board_;
  SerialPort port_;
  FrameSplitter splitter_;
  std::vector<Frame> got_;
  std::size_t bad_ = 0;
  std::uint16_t seq_ = 0;
};

// Steps the board from t0 to t1 in 1 ms steps.
void run(BoardEmulator& b, double t0, double t1) {
  for (long k = std::lround(t0 * 1000) + 1; k <= std::lround(t1 * 1000); ++k) b.step(k * 1e-3);
}

TEST(BoardEmulator, PrintsAPtyDeviceAndAnswersInfo) {
  BoardEmulator board(agent1_board());
  EXPECT_EQ(board.device().rfind("/dev/pts/", 0), 0u) << board.device();
  Host host(board);
  host.send(InfoRequestFrame{});
  ASSERT_TRUE(wait_until([&] {
    board.receive(0);
    return board.stats().info_requests == 1;
  }));
  ASSERT_TRUE(host.wait_frames(1));
  const auto info = std::get<InfoFrame>(host.frames().at(0));
  EXPECT_EQ(info.protocol_version, kProtocolVersion);
  EXPECT_EQ(info.ticks_per_rev, 4096u);
  EXPECT_EQ(info.encoder_rate_hz, 200);
  EXPECT_EQ(info.watchdog_ms, 100);
  EXPECT_EQ(info.boot_id, board.boot_id());
  EXPECT_FLOAT_EQ(info.torque_per_count, 0.001f);
}

TEST(BoardEmulator, SendsEncoderFramesAt200Hz) {
  BoardEmulator board(agent1_board());
  Host host(board);
  board.step(0);
  run(board, 0, 1.0);
  ASSERT_TRUE(host.wait_frames(201));
  const auto e = host.encoders();
  ASSERT_EQ(e.size(), 201u);  // t = 0, 5 ms, ..., 1 s
  for (std::size_t i = 1; i < e.size(); ++i) {
    EXPECT_EQ(e[i].seq, static_cast<std::uint16_t>(e[i - 1].seq + 1));
    EXPECT_EQ(e[i].time_us - e[i - 1].time_us, 5000u);
    EXPECT_EQ(e[i].boot_id, board.boot_id());
  }
  EXPECT_TRUE(e.back().status & kStatusWatchdog) << "no COMMAND yet: motors zero";
}

TEST(BoardEmulator, WatchdogZeroesTheMotorsWhenNoCommandCameFor100ms) {
  BoardEmulator board(agent1_board());
  Host host(board);
  EXPECT_TRUE(board.watchdog_tripped());
  run(board, 0, 0.010);
  host.command(1500, 1500);  // taken at t = 10 ms
  EXPECT_FALSE(board.watchdog_tripped());
  EXPECT_DOUBLE_EQ(board.torque().right, 1.5);
  run(board, 0.010, 0.110);  // exactly 100 ms later: still driven
  EXPECT_FALSE(board.watchdog_tripped());
  EXPECT_DOUBLE_EQ(board.torque().left, 1.5);
  EXPECT_GT(board.state().v, 0.0);
  run(board, 0.110, 0.111);  // 101 ms: tripped
  EXPECT_TRUE(board.watchdog_tripped());
  EXPECT_EQ(board.torque().right, 0.0);
  EXPECT_EQ(board.torque().left, 0.0);
  EXPECT_EQ(board.stats().watchdog_trips, 1u);
  run(board, 0.111, 0.130);
  ASSERT_TRUE(host.wait_frames(27));
  const auto e = host.encoders();
  EXPECT_TRUE(e.back().status & kStatusWatchdog);
  EXPECT_FALSE(e.back().status & kStatusEnabled);
  EXPECT_EQ(e.back().command_seq, 1);
  // The robot coasts to rest under its friction.
  const double v = board.state().v;
  run(board, 0.130, 3.0);
  EXPECT_LT(board.state().v, 0.2 * v);
  // A COMMAND clears it.
  host.command(100, 100);
  EXPECT_FALSE(board.watchdog_tripped());
  EXPECT_DOUBLE_EQ(board.torque().right, 0.1);
}

TEST(BoardEmulator, DisabledCommandsMeanZeroTorqueAndLimitsClamp) {
  BoardEmulator board(agent1_board());
  Host host(board);
  host.command(2000, -2000, false);
  EXPECT_FALSE(board.watchdog_tripped());
  EXPECT_FALSE(board.enabled());
  EXPECT_EQ(board.torque().right, 0.0);
  host.command(30000, -30000);  // beyond the board's 12 N m
  EXPECT_DOUBLE_EQ(board.torque().right, 12.0);
  EXPECT_DOUBLE_EQ(board.torque().left, -12.0);
  run(board, 0, 0.005);
  ASSERT_TRUE(host.wait_frames(2));
  EXPECT_TRUE(host.encoders().back().status & kStatusClamped);
  EXPECT_TRUE(host.encoders().back().status & kStatusEnabled);
}

TEST(BoardEmulator, ThePlantIsSimsUnderTheCommandedTorques) {
  BoardConfig c = agent1_board();
  c.start = {0.5, -0.2, 0.3};
  BoardEmulator board(c);
  Host host(board);
  sim::SimulatedRobot reference(c.params, c.start, std::nullopt);
  const control::BodyInputs u = control::to_inputs(c.params, {2.0, 1.0});
  double t = 0;
  for (int period = 0; period < 50; ++period) {  // 0.5 s, a COMMAND every 10 ms
    host.command(2000, 1000);
    run(board, t, t + 0.010);
    t += 0.010;
    for (int k = 0; k < 10; ++k) reference.advance(u, 1e-3);
  }
  EXPECT_NEAR(board.state().x, reference.state().x, 1e-12);
  EXPECT_NEAR(board.state().y, reference.state().y, 1e-12);
  EXPECT_NEAR(board.state().theta, reference.state().theta, 1e-12);
  EXPECT_NEAR(board.state().v, reference.state().v, 1e-12);
}

TEST(BoardEmulator, CountsAreQuantisedWheelTurnsPlusZeta) {
  for (double zeta : {0.0, 1e-5}) {
    BoardConfig c = agent1_board();
    c.zeta = zeta;
    c.initial_count = INT32_MAX - 50;  // the counters wrap during the run
    BoardEmulator board(c);
    Host host(board);
    double t = 0;
    for (int period = 0; period < 100; ++period) {  // 1 s forward, turning left
      host.command(3000, 2000);
      run(board, t, t + 0.010);
      t += 0.010;
    }
    ASSERT_TRUE(host.wait_frames(201));
    const auto e = host.encoders();
    const double mpc = 2 * std::numbers::pi * c.params.r / 4096;
    // Recover the true wheel travel from the body motion: Δs ± l Δθ is exact for the plant.
    double travel_r = 0, travel_l = 0;
    {
      sim::SimulatedRobot reference(c.params, {}, std::nullopt);
      const control::BodyInputs u = control::to_inputs(c.params, {3.0, 2.0});
      for (int k = 0; k < 1000; ++k) {
        const auto p = reference.advance(u, 1e-3);
        travel_r += p.wheels.right, travel_l += p.wheels.left;
      }
    }
    const double frames = static_cast<double>(e.size());
    const auto counts = [&](std::int32_t now) {
      return static_cast<std::int64_t>(static_cast<std::uint32_t>(now) -
                                       static_cast<std::uint32_t>(INT32_MAX - 50));
    };
    EXPECT_EQ(counts(e.back().right),
              static_cast<std::int64_t>(std::floor((travel_r + frames * zeta) / mpc)));
    EXPECT_EQ(counts(e.back().left),
              static_cast<std::int64_t>(std::floor((travel_l + frames * zeta) / mpc)));
    EXPECT_LT(e.back().right, 0) << "wrapped past INT32_MAX";
  }
}

TEST(BoardEmulator, RandomDropsAndCrcErrorsAreSeeded) {
  auto bad_and_dropped = [](std::uint64_t seed) {
    BoardConfig c = agent1_board();
    c.crc_error_rate = 0.1;
    c.drop_rate = 0.1;
    c.seed = seed;
    BoardEmulator board(c);
    Host host(board);
    run(board, 0, 1.0);
    EXPECT_TRUE(host.wait_frames(board.stats().frames_sent));
    EXPECT_EQ(host.bad(), board.stats().frames_corrupted);
    EXPECT_EQ(host.encoders().size() + host.bad() + board.stats().frames_dropped, 201u);
    return std::pair{board.stats().frames_corrupted, board.stats().frames_dropped};
  };
  const auto a = bad_and_dropped(5), b = bad_and_dropped(5);
  EXPECT_EQ(a, b);
  EXPECT_GT(a.first, 5u);
  EXPECT_GT(a.second, 5u);
}

TEST(BoardEmulator, StallNeitherReadsNorWritesAndTheWatchdogTrips) {
  BoardEmulator board(agent1_board());
  Host host(board);
  host.command(1000, 1000);
  board.inject(BoardFault::kStall, 0.050, 0.5);
  run(board, 0, 0.049);
  ASSERT_TRUE(host.wait_frames(10));
  const std::uint64_t commands = board.stats().commands;
  run(board, 0.049, 0.300);
  EXPECT_TRUE(board.fault_active(BoardFault::kStall));
  EXPECT_TRUE(board.watchdog_tripped()) << "no COMMAND read for more than 100 ms";
  EXPECT_EQ(board.torque().right, 0.0);
  host.send(CommandFrame{9, kFlagEnable, 500, 500});  // queued, not read
  run(board, 0.300, 0.549);
  EXPECT_EQ(board.stats().commands, commands);
  EXPECT_EQ(board.stats().frames_sent, 10u) << "frames at 0..45 ms only";
  run(board, 0.549, 0.560);  // the stall ends at 550 ms: the queued COMMAND is read
  EXPECT_FALSE(board.fault_active(BoardFault::kStall));
  EXPECT_EQ(board.stats().commands, commands + 1);
  EXPECT_FALSE(board.watchdog_tripped());
  EXPECT_GT(board.stats().frames_sent, 10u);
}

TEST(BoardEmulator, SilenceStopsEncoderFramesButTakesCommands) {
  BoardEmulator board(agent1_board());
  Host host(board);
  board.inject(BoardFault::kSilence, 0.0, 0.1);
  run(board, 0, 0.099);
  host.command(700, 700);
  EXPECT_DOUBLE_EQ(board.torque().right, 0.7);
  EXPECT_EQ(board.stats().frames_sent, 0u);
  EXPECT_EQ(board.stats().frames_dropped, 20u);
  run(board, 0.099, 0.100);
  ASSERT_TRUE(host.wait_frames(1));
}

TEST(BoardEmulator, BurstCorruptsEveryFrame) {
  BoardEmulator board(agent1_board());
  Host host(board);
  board.inject(BoardFault::kBurst, 0.0, 0.05);
  run(board, 0, 0.060);
  ASSERT_TRUE(host.wait_frames(13));
  EXPECT_EQ(host.bad(), 10u);
  EXPECT_EQ(host.encoders().size(), 3u);
}

TEST(BoardEmulator, UnplugClosesThePortAndTheLinkComesBack) {
  test::TempDir dir("board_unplug");
  BoardConfig c = agent1_board();
  c.link = dir.file("board");
  auto board = std::make_unique<BoardEmulator>(c);
  EXPECT_EQ(board->device(), c.link);
  ASSERT_TRUE(std::filesystem::is_symlink(c.link));
  {
    Host host(*board);
    host.command(1000, 1000);
    board->inject(BoardFault::kUnplug, 0.010, 0.2);
    run(*board, 0, 0.020);
    EXPECT_FALSE(board->plugged());
    EXPECT_FALSE(std::filesystem::exists(std::filesystem::symlink_status(c.link)));
    std::array<std::uint8_t, 64> buf;
    ASSERT_TRUE(wait_until([&] { return host.port().read(buf).closed; }))
        << "the host sees the hang-up";
    run(*board, 0.020, 0.200);
    EXPECT_TRUE(board->watchdog_tripped());
    EXPECT_EQ(board->torque().right, 0.0);
  }
  run(*board, 0.200, 0.211);
  EXPECT_TRUE(board->plugged());
  ASSERT_TRUE(std::filesystem::is_symlink(c.link));
  Host again(*board);
  again.command(200, 200);
  EXPECT_DOUBLE_EQ(board->torque().right, 0.2);
  EXPECT_EQ(board->stats().unplugs, 1u);
  board.reset();
  EXPECT_FALSE(std::filesystem::exists(std::filesystem::symlink_status(c.link)))
      << "removed at exit";
}

TEST(BoardEmulator, RefusesToReplaceAFileWithItsLink) {
  test::TempDir dir("board_link");
  BoardConfig c = agent1_board();
  c.link = dir.file("taken");
  std::fclose(std::fopen(c.link.c_str(), "w"));
  EXPECT_THROW(BoardEmulator{c}, std::runtime_error);
}

TEST(BoardEmulator, ABadConfigurationIsRefused) {
  BoardConfig c = agent1_board();
  c.watchdog = 0.2;
  EXPECT_THROW(BoardEmulator{c}, std::invalid_argument);
  c = agent1_board();
  c.drop_rate = 1.5;
  EXPECT_THROW(BoardEmulator{c}, std::invalid_argument);
  EXPECT_EQ(board_fault_from("stall"), BoardFault::kStall);
  EXPECT_EQ(board_fault_from("unplug"), BoardFault::kUnplug);
  EXPECT_FALSE(board_fault_from("melt"));
}

}  // namespace
}  // namespace testbed::robot
