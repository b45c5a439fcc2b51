// The Drive of a real robot: a motor board on a serial port, speaking the frames of
// serial_protocol.h (docs/hardware.md). apply() sends one COMMAND; read() drains the port,
// turns ENCODER count deltas into wheel displacements (2πr / ticks_per_rev per count) and
// measures v and ω over the board's timestamps. It reports a fault — the control loop then
// applies zero torque — while the port is closed, no ENCODER frame came for silence_timeout,
// a burst of bad frames arrived, the board's INFO does not match the robot file, the board
// flags a fault, or its COMMAND echo shows that commands do not reach it. A closed port is
// reopened with backoff, a silent one is closed and reopened after reopen_after.
// Never blocks (non-blocking reads and writes). Silence and backoff are measured on a
// monotonic clock (injectable for tests), not by counting reads: after a stall of the
// control loop its catch-up ticks come in quick succession, and are not silence. Speeds
// are measured on the board's own timestamps.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "robot_client/drive.h"
#include "robot_client/hardware_robot.h"
#include "robot_client/serial_port.h"
#include "robot_client/serial_protocol.h"

namespace testbed::robot {

struct SerialDriveConfig {
  std::string path;               // the port, e.g. /dev/ttyUSB0
  int baud = 115200;              // [bit/s]
  control::RobotParams params;    // l, r, max_torque of the robot
  HardwareSpec hardware;          // ticks_per_rev, torque_per_count
  double silence_timeout = 0.05;  // [s] without an ENCODER frame: fault
  double reopen_after = 1.0;      // [s] of silence after which the port is closed and reopened
  int error_window = 10;          // the last frames looked at for a burst of bad frames, 1..64
  int error_burst = 5;            // bad frames among them that make a fault, 1..error_window
  int clear_frames = 10;          // consecutive good frames that end a burst fault, >= 1
  int command_lag = 10;           // COMMANDs sent but not echoed by the board that ...
  int lag_frames = 4;             // ... on this many consecutive ENCODER frames make a fault
  double velocity_window = 0.04;  // [s] of board time over which v and ω are measured, > 0
  double reopen_min = 0.1;        // [s] wait before reopening a closed port; doubles per failure
  double reopen_max = 0.5;        // [s] longest wait between attempts
  double info_every = 0.5;        // [s] INFO_REQUEST resent this often until INFO comes
  // Monotonic time [s]; empty: CLOCK_MONOTONIC. Tests pass their own.
  std::function<double()> clock;

  // Throws std::invalid_argument naming the field.
  void validate() const;
};

struct SerialDriveStats {
  std::uint64_t encoder_frames = 0;    // good ENCODER frames
  std::uint64_t info_frames = 0;       // good INFO frames
  std::uint64_t bad_frames = 0;        // frames that failed to decode (CRC, COBS, length, type)
  std::uint64_t lost_frames = 0;       // ENCODER sequence gaps
  std::uint64_t commands = 0;          // COMMANDs written
  std::uint64_t commands_dropped = 0;  // COMMANDs not written (the port's buffer was full)
  std::uint64_t opens = 0, open_failures = 0, closes = 0;
  std::uint64_t board_resets = 0;      // boot_id changes: counts restarted, odometry kept
  std::uint16_t last_encoder_seq = 0;  // of the newest good ENCODER frame
  std::uint16_t last_command_seq = 0;  // of the newest COMMAND written
};

class SerialDrive final : public Drive {
 public:
  // Opens the port at once when it can; a port that is not there yet is retried from read().
  explicit SerialDrive(SerialDriveConfig config);
  ~SerialDrive() override;  // sends a last COMMAND with the motors disabled
  SerialDrive(const SerialDrive&) = delete;
  SerialDrive& operator=(const SerialDrive&) = delete;

  void apply(const control::WheelTorques& tau) override;
  DriveReading read(double dt) override;  // poll(), then the period's reading (dt unused)
  // Drains the port now (frames decoded, displacements kept for the next read) without
  // ending the period. Never blocks.
  void poll();
  DriveReading coast(double) override { return {}; }  // the board's watchdog stopped the motors
  std::string describe(DriveStatus status) const override;

  const SerialDriveStats& stats() const { return stats_; }
  bool port_open() const { return port_.is_open(); }
  const std::optional<serial::InfoFrame>& board_info() const { return info_; }
  // The wheel torque a command count stands for [N m], and the count a torque becomes.
  std::int16_t to_count(double torque) const;

 private:
  struct Sample {
    std::int64_t t_us;   // unwrapped board time [µs]
    std::int64_t right;  // unwrapped cumulative counts
    std::int64_t left;
  };

  void open_port();
  void close_port(const std::string& why, bool backoff);
  bool drain();  // true when an ENCODER frame came
  bool on_frame(const serial::DecodedFrame& d);
  void on_encoder(const serial::EncoderFrame& f);
  void on_info(const serial::InfoFrame& f);
  void note_frame(bool bad);
  void update_velocity();
  void send(const serial::Frame& frame);
  DriveStatus status() const;
  double now() const;  // the clock [s since t0_]

  SerialDriveConfig cfg_;
  double metres_per_count_;
  int max_count_;
  SerialPort port_;
  serial::FrameSplitter splitter_;
  SerialDriveStats stats_;

  // Time and the port's life.
  double elapsed_ = 0;  // the clock at the last read [s since t0_]
  double next_open_ = 0;
  double backoff_;
  double info_due_ = 0;
  std::string port_error_;  // why the port is closed
  std::optional<serial::InfoFrame> info_;
  std::string mismatch_;  // why the board's INFO is refused
  bool frame_since_open_ = false;
  double t0_ = 0;             // the clock at construction [s]
  double last_frame_at_ = 0;  // when the newest ENCODER frame was drained [s since t0_]
  double opened_at_ = 0;      // when the port was last opened [s since t0_]

  // Counts.
  bool have_counts_ = false, have_seq_ = false;
  std::uint32_t boot_id_ = 0;
  std::int32_t last_right_ = 0, last_left_ = 0;
  std::uint32_t last_time_us_ = 0;
  std::uint16_t last_seq_ = 0;
  Sample now_{0, 0, 0};
  std::array<Sample, 64> history_{};
  std::size_t history_size_ = 0, history_head_ = 0;
  control::WheelDisplacements pending_;
  double v_ = 0, omega_ = 0;
  std::uint8_t board_status_ = 0;

  // Bad-frame bursts.
  std::array<std::uint8_t, 64> window_{};
  std::size_t window_pos_ = 0;
  int window_bad_ = 0;
  bool burst_ = false;
  int good_run_ = 0;

  // Commands.
  std::uint16_t command_seq_ = 0;
  int lag_run_ = 0;
  bool faulted_ = true;  // the last read's verdict; COMMANDs are disabled while it holds
  std::array<std::uint8_t, 2 * (serial::kMaxEncoded + 1)> out_{};
  std::size_t out_size_ = 0;  // bytes of a frame the port did not take yet
};

}  // namespace testbed::robot
