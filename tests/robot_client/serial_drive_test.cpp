// robot_client/serial_drive.*: the serial Drive against a scripted board on a pty (exact
// frames): start-up, counts to displacements and speeds (across wrap-around), INFO checks,
// and each fault rule — silence, a burst of bad frames, a hung-up port and its reopening,
// a board fault, commands that do not arrive, a board restart.
#include "robot_client/serial_drive.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "tests/robot_client/serial_test_util.h"

namespace testbed::robot {
namespace {

using namespace serial;
using test::FakeBoard;
using test::wait_until;

constexpr std::uint32_t kBoot = 7;
constexpr double kDt = 0.01;  // control period [s]

// The drive's clock: advanced by tick(), one control period at a time.
double g_now = 0;

SerialDriveConfig config(const std::string& path) {
  g_now = 0;
  SerialDriveConfig c;
  c.clock = [] { return g_now; };
  c.path = path;
  c.params = control::agent1_params();
  c.params.max_torque = 12.0;
  c.hardware = {4096, 0.001};
  return c;
}

double metres_per_count() { return 2 * std::numbers::pi * 0.101 / 4096; }

InfoFrame good_info() {
  InfoFrame i;
  i.ticks_per_rev = 4096, i.encoder_rate_hz = 200, i.watchdog_ms = 100, i.boot_id = kBoot;
  i.torque_per_count = 0.001f;
  return i;
}

EncoderFrame frame(std::uint16_t seq, std::uint32_t t_us, std::int32_t r, std::int32_t l,
                   std::uint16_t command_seq = 0, std::uint8_t status = kStatusEnabled,
                   std::uint32_t boot = kBoot) {
  return {seq, t_us, r, l, status, command_seq, boot};
}

// One control period: the clock moves on by kDt, then the drive reads.
DriveReading tick(SerialDrive& d) {
  g_now += kDt;
  return d.read(kDt);
}

std::uint64_t seen(const SerialDrive& d) {
  return d.stats().encoder_frames + d.stats().info_frames + d.stats().bad_frames;
}

// Sends frames and waits until the drive has taken them in (poll(), no period ends).
void deliver(FakeBoard& b, SerialDrive& d, const std::vector<Frame>& frames,
             std::uint16_t crc_xor = 0) {
  const std::uint64_t before = seen(d);
  for (const Frame& f : frames) b.send(f, crc_xor);
  ASSERT_TRUE(wait_until([&] {
    d.poll();
    return seen(d) >= before + frames.size();
  }));
}

// A drive that has started: the board answered its INFO_REQUEST and sent a first frame.
struct Started : ::testing::Test {
  FakeBoard board;
  SerialDrive drive{config(board.path())};
  std::uint16_t seq = 0;
  std::uint32_t t_us = 1000;
  std::int32_t right = 0, left = 0;

  void SetUp() override {
    ASSERT_TRUE(wait_until([&] { return board.info_requests() == 1; }));
    deliver(board, drive, {good_info(), next(0, 0)});
    ASSERT_FALSE(tick(drive).fault());
  }
  // The next ENCODER frame, 5 ms after the one before, with the wheels dr, dl counts on.
  EncoderFrame next(std::int32_t dr, std::int32_t dl, std::uint8_t status = kStatusEnabled) {
    right += dr, left += dl, t_us += 5000;
    return frame(++seq, t_us, right, left, drive.stats().last_command_seq, status);
  }
  // One control period with two frames.
  DriveReading period(std::int32_t dr = 0, std::int32_t dl = 0,
                      std::uint8_t status = kStatusEnabled) {
    deliver(board, drive, {next(dr, dl, status), next(dr, dl, status)});
    return tick(drive);
  }
};

// ---- start-up --------------------------------------------------------------------------

TEST(SerialDriveStart, FaultedAndDisabledUntilTheBoardSendsEncoderAndInfo) {
  FakeBoard board;
  SerialDrive drive(config(board.path()));
  EXPECT_TRUE(drive.port_open());
  ASSERT_TRUE(wait_until([&] { return board.info_requests() == 1; }));
  DriveReading r = tick(drive);
  EXPECT_TRUE(r.fault());
  EXPECT_EQ(drive.describe(r.status), "waiting for the board's first encoder frame");
  drive.apply({1.0, 1.0});
  ASSERT_TRUE(wait_until([&] { return board.commands().size() == 1; }));
  EXPECT_EQ(board.commands()[0].flags, 0) << "a faulted drive sends disabled commands";
  EXPECT_EQ(board.commands()[0].right, 0);

  deliver(board, drive, {frame(1, 5000, 0, 0)});
  r = tick(drive);
  EXPECT_EQ(drive.describe(r.status), "waiting for the board's INFO frame");
  deliver(board, drive, {good_info()});
  r = tick(drive);
  EXPECT_FALSE(r.fault()) << drive.describe(r.status);
  ASSERT_TRUE(drive.board_info());
  EXPECT_EQ(drive.board_info()->ticks_per_rev, 4096u);
  drive.apply({1.0, -2.0});
  ASSERT_TRUE(wait_until([&] { return board.commands().size() == 2; }));
  const CommandFrame c = board.commands()[1];
  EXPECT_EQ(c.flags, kFlagEnable);
  EXPECT_EQ(c.right, 1000);
  EXPECT_EQ(c.left, -2000);
  EXPECT_EQ(c.seq, 2);
}

TEST(SerialDriveStart, AMissingPortIsRetriedWithBackoff) {
  test::TempDir dir("serial_backoff");
  SerialDrive drive(config(dir.file("ttyUSB9")));
  EXPECT_FALSE(drive.port_open());
  EXPECT_EQ(drive.stats().open_failures, 1u);
  const DriveReading r = tick(drive);
  EXPECT_TRUE(r.fault());
  EXPECT_NE(drive.describe(r.status).find("serial port closed"), std::string::npos)
      << drive.describe(r.status);
  EXPECT_NE(drive.describe(r.status).find("No such file or directory"), std::string::npos)
      << drive.describe(r.status);
  // Attempts at 0 (constructor), 0.1, 0.3, 0.7, 1.2, 1.7, 2.2, 2.7 and 3.2 s: the wait
  // doubles from 0.1 s up to 0.5 s.
  for (int i = 1; i < 345; ++i) tick(drive);
  EXPECT_EQ(drive.stats().open_failures, 9u);
  drive.apply({1, 1});  // nothing to write to: no crash, nothing counted
  EXPECT_EQ(drive.stats().commands, 0u);
}

TEST(SerialDriveStart, TorquesBecomeClampedCounts) {
  FakeBoard board;
  const SerialDrive drive(config(board.path()));
  EXPECT_EQ(drive.to_count(1.0), 1000);
  EXPECT_EQ(drive.to_count(-0.0015), -2);   // rounds half away from zero
  EXPECT_EQ(drive.to_count(100.0), 12000);  // max_torque
  EXPECT_EQ(drive.to_count(-100.0), -12000);
  EXPECT_EQ(drive.to_count(std::nan("")), 0);
  EXPECT_EQ(drive.to_count(INFINITY), 0);
}

TEST(SerialDriveStart, ABadConfigurationIsRefused) {
  SerialDriveConfig c = config("/dev/null");
  c.baud = 12345;
  EXPECT_THROW(SerialDrive{c}, std::invalid_argument);
  c = config("/dev/null");
  c.params.max_torque.reset();
  EXPECT_THROW(SerialDrive{c}, std::invalid_argument);
  c = config("/dev/null");
  c.error_burst = 11;
  EXPECT_THROW(SerialDrive{c}, std::invalid_argument);
}

TEST(SerialDriveStart, APortThatIsNotATtyIsRefused) {
  test::TempDir dir("serial_notty");
  const std::string file = dir.file("plain");
  std::fclose(std::fopen(file.c_str(), "w"));
  SerialDrive drive(config(file));
  EXPECT_FALSE(drive.port_open());
  EXPECT_NE(drive.describe(tick(drive).status).find("not a serial port"), std::string::npos);
}

// ---- counts, displacements, speeds -----------------------------------------------------

TEST_F(Started, CountsBecomeWheelDisplacements) {
  const DriveReading r = period(40, -12);
  EXPECT_FALSE(r.fault());
  EXPECT_NEAR(r.wheels.right, 80 * metres_per_count(), 1e-12);
  EXPECT_NEAR(r.wheels.left, -24 * metres_per_count(), 1e-12);
  const DriveReading quiet = tick(drive);  // no frames: no displacement (and not yet a fault)
  EXPECT_EQ(quiet.wheels.right, 0.0);
  EXPECT_FALSE(quiet.fault());
}

TEST_F(Started, SpeedsComeFromCountsOverBoardTime) {
  // 10 counts right and 6 left per 5 ms, for 50 ms: a constant v and ω.
  DriveReading r;
  for (int i = 0; i < 5; ++i) r = period(10, 6);
  const double vr = 10 * metres_per_count() / 0.005, vl = 6 * metres_per_count() / 0.005;
  EXPECT_NEAR(r.v, (vr + vl) / 2, 1e-9);
  EXPECT_NEAR(r.omega, (vr - vl) / (2 * 0.23), 1e-9);
}

TEST(SerialDriveCounts, WrapAroundOfCountsAndBoardTime) {
  FakeBoard board;
  SerialDrive drive(config(board.path()));
  ASSERT_TRUE(wait_until([&] { return board.info_requests() == 1; }));
  const std::int32_t r0 = INT32_MAX - 15, l0 = INT32_MIN + 15;
  const std::uint32_t t0 = 0xFFFFFFFFu - 6000;
  deliver(board, drive, {good_info(), frame(1, t0, r0, l0)});
  tick(drive);
  // +30 right and −30 left counts: both counters wrap, and so does the board clock.
  const auto r1 = static_cast<std::int32_t>(static_cast<std::uint32_t>(r0) + 30u);
  const auto l1 = static_cast<std::int32_t>(static_cast<std::uint32_t>(l0) - 30u);
  deliver(board, drive, {frame(2, t0 + 10000u, r1, l1)});
  const DriveReading r = tick(drive);
  EXPECT_FALSE(r.fault()) << drive.describe(r.status);
  EXPECT_NEAR(r.wheels.right, 30 * metres_per_count(), 1e-12);
  EXPECT_NEAR(r.wheels.left, -30 * metres_per_count(), 1e-12);
  EXPECT_NEAR(r.v, 0.0, 1e-12);
  EXPECT_NEAR(r.omega, 60 * metres_per_count() / (2 * 0.23) / 0.010, 1e-9);
}

TEST_F(Started, SequenceGapsAreCountedAsLostFrames) {
  seq += 3;  // three frames never arrive
  period(1, 1);
  EXPECT_EQ(drive.stats().lost_frames, 3u);
}

TEST_F(Started, ABoardRestartStartsANewBaseline) {
  period(100, 100);
  // The board restarts: new boot id, counts from 0. No jump of −(counts so far).
  const std::uint32_t new_boot = 99;
  deliver(board, drive, {frame(1, 10, 0, 0, 0, kStatusWatchdog, new_boot)});
  DriveReading r = tick(drive);
  EXPECT_EQ(r.wheels.right, 0.0);
  EXPECT_EQ(drive.stats().board_resets, 1u);
  deliver(board, drive,
          {frame(2, 5010, 8, 8, drive.stats().last_command_seq, kStatusEnabled, new_boot)});
  r = tick(drive);
  EXPECT_NEAR(r.wheels.right, 8 * metres_per_count(), 1e-12);
}

// ---- INFO and board status -------------------------------------------------------------

TEST(SerialDriveInfo, AnInfoThatContradictsTheRobotFileIsAFault) {
  struct Case {
    InfoFrame info;
    const char* words;
  };
  InfoFrame ticks = good_info(), scale = good_info(), watchdog = good_info(), version = good_info();
  ticks.ticks_per_rev = 2048;
  scale.torque_per_count = 0.002f;
  watchdog.watchdog_ms = 250;
  version.protocol_version = 2;
  for (const Case& c :
       {Case{ticks, "the board counts 2048 ticks/rev, the robot file says 4096"},
        Case{scale, "the board takes 0.002 N m per count"}, Case{watchdog, "watchdog is 250 ms"},
        Case{version, "protocol version 2"}}) {
    FakeBoard board;
    SerialDrive drive(config(board.path()));
    deliver(board, drive, {c.info, frame(1, 5000, 0, 0)});
    const DriveReading r = tick(drive);
    EXPECT_TRUE(r.fault()) << c.words;
    EXPECT_NE(drive.describe(r.status).find(c.words), std::string::npos)
        << drive.describe(r.status);
    // A good INFO (a corrected board) clears it.
    deliver(board, drive, {good_info(), frame(2, 10000, 0, 0)});
    EXPECT_FALSE(tick(drive).fault());
  }
}

TEST(SerialDriveInfo, AnUnreportedScaleIsNotChecked) {
  FakeBoard board;
  SerialDrive drive(config(board.path()));
  InfoFrame i = good_info();
  i.torque_per_count = 0;
  deliver(board, drive, {i, frame(1, 5000, 0, 0)});
  EXPECT_FALSE(tick(drive).fault());
}

TEST(SerialDriveInfo, InfoRequestIsResentUntilAnswered) {
  FakeBoard board;
  SerialDriveConfig c = config(board.path());
  c.reopen_after = 10;  // a reopen would flush the requests not yet read
  SerialDrive drive(c);
  for (int i = 0; i < 120; ++i) tick(drive);  // 1.2 s: requests at 0, 0.5, 1.0 s
  ASSERT_TRUE(wait_until([&] { return board.info_requests() == 3; }));
}

TEST_F(Started, TheBoardsFaultBitIsAFault) {
  const DriveReading r = period(0, 0, kStatusBoardFault);
  EXPECT_TRUE(r.fault());
  EXPECT_EQ(drive.describe(r.status), "the board reports a fault");
  EXPECT_FALSE(period().fault());
}

TEST_F(Started, CommandsTheBoardDoesNotEchoAreAFault) {
  // The board keeps echoing command 0 while the drive sends: the host → board line is broken.
  const std::uint16_t stuck = drive.stats().last_command_seq;
  auto frame_stuck = [&] {
    t_us += 5000;
    return frame(++seq, t_us, right, left, stuck, kStatusWatchdog);
  };
  int faulted_at = -1;
  for (int k = 0; k < 20 && faulted_at < 0; ++k) {
    drive.apply({1, 1});
    deliver(board, drive, {frame_stuck(), frame_stuck()});
    const DriveReading r = tick(drive);
    if (r.fault()) {
      faulted_at = k;
      EXPECT_EQ(drive.describe(r.status), "commands do not reach the board (no COMMAND echo)");
    }
  }
  // Lag > 10 commands from the 11th period on, on 4 consecutive frames: the 12th period.
  EXPECT_EQ(faulted_at, 11);
  EXPECT_FALSE(period().fault()) << "the echo caught up";
}

// ---- faults: silence, bursts, hang-up --------------------------------------------------

TEST_F(Started, SilenceOfMoreThan50msIsAFaultAndTheNextFrameEndsIt) {
  period(5, 5);                                                                    // 10 ms
  for (int k = 1; k <= 3; ++k) EXPECT_FALSE(tick(drive).fault()) << "period " << k;  // 40 ms
  tick(drive);                                                                     // 50 ms
  const DriveReading r = tick(drive);                                              // 60 ms
  EXPECT_TRUE(r.fault());
  EXPECT_EQ(drive.describe(r.status), "no encoder frame for more than 50 ms");
  drive.apply({2, 2});
  ASSERT_TRUE(wait_until([&] { return board.commands().size() >= 1; }));
  EXPECT_EQ(board.commands().back().flags, 0) << "commands are disabled during the fault";
  EXPECT_EQ(board.commands().back().right, 0);
  // The wheels turned meanwhile: cumulative counts give the whole displacement back.
  const DriveReading back = period(50, 50);
  EXPECT_FALSE(back.fault()) << drive.describe(back.status);
  EXPECT_NEAR(back.wheels.right, 100 * metres_per_count(), 1e-12);
  drive.apply({2, 2});
  ASSERT_TRUE(wait_until([&] { return board.commands().back().flags == kFlagEnable; }));
}

TEST_F(Started, IsolatedBadFramesAndGarbageAreDroppedWithoutAFault) {
  for (int k = 0; k < 20; ++k) {
    deliver(board, drive, {next(1, 1)});
    if (k % 3 == 0) deliver(board, drive, {next(1, 1)}, 0x0100);  // a bad CRC
    if (k % 5 == 0) {                                             // line noise
      const std::uint64_t bad = drive.stats().bad_frames;
      board.raw({0x13, 0x37, 0x00});
      ASSERT_TRUE(wait_until([&] { return drive.poll(), drive.stats().bad_frames == bad + 1; }));
    }
    const DriveReading r = tick(drive);
    EXPECT_FALSE(r.fault()) << "period " << k << ": " << drive.describe(r.status);
  }
  EXPECT_EQ(drive.stats().bad_frames, 7u + 4u);  // 7 bad CRCs, 4 pieces of noise
}

TEST_F(Started, ABurstOfBadFramesIsAFaultUntilTenGoodFrames) {
  std::vector<Frame> bad;
  for (int k = 0; k < 4; ++k) bad.push_back(next(1, 1));
  deliver(board, drive, bad, 0x0F0F);
  EXPECT_FALSE(tick(drive).fault()) << "4 bad of 10: not yet";
  deliver(board, drive, {next(1, 1)}, 0x0F0F);
  DriveReading r = tick(drive);
  EXPECT_TRUE(r.fault());
  EXPECT_EQ(drive.describe(r.status), "burst of bad frames (CRC errors): 5 of the last 10");
  for (int k = 0; k < 9; ++k) {
    deliver(board, drive, {next(1, 1)});
    EXPECT_TRUE(tick(drive).fault()) << "good frame " << k + 1;
  }
  deliver(board, drive, {next(1, 1)});
  r = tick(drive);
  EXPECT_FALSE(r.fault()) << drive.describe(r.status);
  EXPECT_NEAR(r.wheels.right, metres_per_count(), 1e-12);
}

TEST(SerialDriveHangUp, AHungUpPortIsAFaultAndIsReopenedWhenItComesBack) {
  test::TempDir dir("serial_hangup");
  const std::string link = dir.file("board");
  auto board = std::make_unique<FakeBoard>();
  ASSERT_EQ(::symlink(board->path().c_str(), link.c_str()), 0);
  SerialDrive drive(config(link));
  deliver(*board, drive, {good_info(), frame(1, 5000, 100, 100)});
  ASSERT_FALSE(tick(drive).fault());

  board->hang_up();  // unplugged: the pty is gone, and so is the device
  ::unlink(link.c_str());
  DriveReading r = tick(drive);
  EXPECT_TRUE(r.fault());
  EXPECT_NE(drive.describe(r.status).find("serial port closed"), std::string::npos)
      << drive.describe(r.status);
  EXPECT_FALSE(drive.port_open());
  EXPECT_EQ(drive.stats().closes, 1u);
  for (int i = 0; i < 30; ++i) EXPECT_TRUE(tick(drive).fault());  // retries fail meanwhile
  EXPECT_GT(drive.stats().open_failures, 0u);

  board = std::make_unique<FakeBoard>();  // plugged in again
  ASSERT_EQ(::symlink(board->path().c_str(), link.c_str()), 0);
  ASSERT_TRUE(wait_until([&] {
    tick(drive);
    return drive.port_open();
  }));
  EXPECT_EQ(drive.stats().opens, 2u);
  ASSERT_TRUE(wait_until([&] { return board->info_requests() == 1; })) << "INFO is asked again";
  // The same board (same boot id) counted on while unplugged: nothing is lost.
  deliver(*board, drive, {good_info(), frame(2, 900000, 180, 140)});
  r = tick(drive);
  EXPECT_FALSE(r.fault()) << drive.describe(r.status);
  EXPECT_NEAR(r.wheels.right, 80 * metres_per_count(), 1e-12);
  EXPECT_NEAR(r.wheels.left, 40 * metres_per_count(), 1e-12);
}

TEST_F(Started, ASilentPortIsClosedAndReopenedAfterOneSecond) {
  const std::uint64_t opens = drive.stats().opens;
  for (int i = 0; i < 98; ++i) tick(drive);  // 0.99 s since the last frame: not yet
  EXPECT_EQ(drive.stats().opens, opens);
  tick(drive);
  tick(drive);  // 1.01 s
  EXPECT_EQ(drive.stats().opens, opens + 1);
  EXPECT_TRUE(drive.port_open());
  const DriveReading r = tick(drive);
  EXPECT_EQ(drive.describe(r.status), "no encoder frame for more than 50 ms")
      << "the reason stays the same";
  ASSERT_TRUE(wait_until([&] { return board.info_requests() == 2; }));
}

TEST(SerialDriveStop, TheDestructorDisablesTheMotors) {
  FakeBoard board;
  {
    SerialDrive drive(config(board.path()));
    deliver(board, drive, {good_info(), frame(1, 5000, 0, 0)});
    tick(drive);
    drive.apply({3, 3});
  }
  ASSERT_TRUE(wait_until([&] { return board.commands().size() == 2; }));
  EXPECT_EQ(board.commands()[0].flags, kFlagEnable);
  EXPECT_EQ(board.commands()[1].flags, 0);
  EXPECT_EQ(board.commands()[1].right, 0);
}

}  // namespace
}  // namespace testbed::robot
