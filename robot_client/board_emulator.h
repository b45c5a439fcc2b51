// A motor board in software, for hardware-in-the-loop tests (testbed-board-emu): a
// pseudo-terminal whose slave end the daemon opens as its serial port. It speaks the board
// side of serial_protocol.h (docs/hardware.md), integrates the plant of sim/ under the
// commanded torques, latches quantised encoder counts (plus an optional error ζ per frame),
// zeroes the motors when no COMMAND came for 100 ms, and injects faults: corrupted CRCs and
// dropped frames at random, and windows of a stalled port, an encoder silence, a CRC burst or
// an unplugged port. Time is passed in (board seconds since power-up), so tests step it
// deterministically; testbed-board-emu steps it in real time.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "control/odometry.h"
#include "control/plant.h"
#include "robot_client/hardware_robot.h"
#include "robot_client/serial_protocol.h"
#include "sim/simulated_robot.h"

namespace testbed::robot {

enum class BoardFault : std::uint8_t {
  kStall,    // the board neither reads nor writes (its watchdog then zeroes the motors)
  kSilence,  // no ENCODER frames; COMMANDs are still taken
  kBurst,    // every frame sent has a bad CRC
  kUnplug,   // the port goes away (the pty closes, the link disappears) and comes back
};
inline constexpr int kBoardFaults = 4;
const char* to_string(BoardFault f);
std::optional<BoardFault> board_fault_from(std::string_view name);  // "stall", ...

struct FaultWindow {
  BoardFault kind = BoardFault::kStall;
  double start = 0;     // board time [s]
  double duration = 0;  // [s]
};

struct BoardConfig {
  control::RobotParams params;      // the true plant; max_torque is the board's own limit
  HardwareSpec hardware;            // ticks_per_rev, torque_per_count
  control::Pose2 start;             // the plant's pose at power-up, where the lab placed it
  double zeta = 0;                  // error ζ added to each wheel's travel per ENCODER frame [m]
  std::int64_t initial_count = 0;   // both counters at power-up (to exercise wrap-around)
  std::uint64_t seed = 1;           // random faults and the boot id
  double plant_rate = 1000;         // plant integration [Hz]
  double encoder_rate = 200;        // ENCODER frames [Hz]
  double watchdog = 0.1;            // no COMMAND this long: motors zero [s]
  double crc_error_rate = 0;        // probability that an ENCODER frame's CRC is corrupted
  double drop_rate = 0;             // probability that an ENCODER frame is not sent
  std::vector<FaultWindow> faults;  // scheduled windows
  std::string link;                 // a symlink to the device that survives unplugging; "" = none
  std::uint16_t firmware_version = 1;

  // Throws std::invalid_argument naming the field.
  void validate() const;
};

struct BoardStats {
  std::uint64_t commands = 0, info_requests = 0, bad_frames = 0, info_sent = 0;
  std::uint64_t frames_sent = 0, frames_dropped = 0, frames_corrupted = 0, write_full = 0;
  std::uint64_t watchdog_trips = 0, unplugs = 0;
};

class BoardEmulator {
 public:
  // Opens the pseudo-terminal (and the link). Throws std::runtime_error when it cannot.
  explicit BoardEmulator(BoardConfig config);
  ~BoardEmulator();  // closes the pty, removes the link
  BoardEmulator(const BoardEmulator&) = delete;
  BoardEmulator& operator=(const BoardEmulator&) = delete;

  // The path a daemon opens: the link, or the slave device (/dev/pts/N).
  const std::string& device() const { return cfg_.link.empty() ? slave_ : cfg_.link; }
  const std::string& slave_path() const { return slave_; }

  // Advances to board time `now` [s] (non-decreasing): takes the COMMANDs that arrived, runs
  // the watchdog, integrates the plant, sends the ENCODER frame when one is due.
  void step(double now);
  // Takes the COMMANDs that arrived, and nothing else (tests wait on it for bytes in flight).
  void receive(double now);

  void inject(BoardFault kind, double start, double duration);
  void set_crc_error_rate(double p) { cfg_.crc_error_rate = p; }
  void set_drop_rate(double p) { cfg_.drop_rate = p; }

  const control::RobotState& state() const { return robot_.state(); }  // the true state
  control::WheelTorques torque() const;                                // applied now [N m]
  bool watchdog_tripped() const { return tripped_; }
  bool enabled() const { return command_.flags & serial::kFlagEnable; }
  bool plugged() const { return master_ >= 0; }
  bool fault_active(BoardFault kind) const { return active_[static_cast<int>(kind)]; }
  std::int32_t right_count() const {
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(counts_[0]));
  }
  std::int32_t left_count() const {
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(counts_[1]));
  }
  std::uint32_t boot_id() const { return boot_id_; }
  const serial::CommandFrame& last_command() const { return command_; }
  std::uint16_t last_frame_seq() const { return frame_seq_; }  // of the newest ENCODER frame made
  const BoardStats& stats() const { return stats_; }
  double time() const { return now_; }

  // Lifecycle events for a log ("watchdog tripped: motors zero", "host disabled the motors").
  std::function<void(double t, const std::string& what)> on_event;

 private:
  void open_pty();
  void close_pty();
  void update_faults(double now);
  void read_port(double now);
  void on_frame(const serial::DecodedFrame& d, double now);
  void send(const serial::Frame& f, std::uint16_t crc_xor = 0);
  void send_encoder(double now);
  void event(double t, const std::string& what) const;
  bool chance(double p);

  BoardConfig cfg_;
  sim::SimulatedRobot robot_;
  double metres_per_count_;
  std::mt19937_64 rng_;
  std::uint32_t boot_id_;
  int master_ = -1, slave_keep_ = -1;
  std::string slave_;
  serial::FrameSplitter splitter_;
  BoardStats stats_;
  bool resync_ = false;  // a frame was cut short: start the next with a delimiter

  double now_ = 0, plant_t_ = 0, next_frame_ = 0;
  double last_command_t_ = -1;
  bool tripped_ = true;  // no COMMAND yet: motors zero
  bool rx_error_ = false;
  bool clamped_ = false;
  serial::CommandFrame command_{};
  bool active_[kBoardFaults] = {};
  double travel_[2] = {0, 0};  // true wheel travel since power-up, right and left [m]
  double zeta_total_ = 0;
  std::int64_t counts_[2] = {0, 0};
  std::uint16_t frame_seq_ = 0;
};

}  // namespace testbed::robot
