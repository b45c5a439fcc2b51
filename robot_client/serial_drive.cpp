#include "robot_client/serial_drive.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <numbers>
#include <stdexcept>

namespace testbed::robot {

using namespace serial;

void SerialDriveConfig::validate() const {
  auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(what);
  };
  require(!path.empty(), "path: required");
  require(supported_baud(baud), "baud: not a termios baud rate");
  params.validate();
  hardware.validate(params);
  require(silence_timeout > 0, "silence_timeout: must be > 0");
  require(reopen_after > silence_timeout, "reopen_after: must be > silence_timeout");
  require(error_window >= 1 && error_window <= 64, "error_window: must be in 1..64");
  require(error_burst >= 1 && error_burst <= error_window,
          "error_burst: must be in 1..error_window");
  require(clear_frames >= 1, "clear_frames: must be >= 1");
  require(command_lag >= 1 && lag_frames >= 1, "command_lag, lag_frames: must be >= 1");
  require(velocity_window > 0, "velocity_window: must be > 0");
  require(reopen_min > 0 && reopen_max >= reopen_min, "reopen_min, reopen_max: 0 < min <= max");
  require(info_every > 0, "info_every: must be > 0");
}

namespace {

SerialDriveConfig validated(SerialDriveConfig c) {
  c.validate();
  return c;
}

}  // namespace

SerialDrive::SerialDrive(SerialDriveConfig config)
    : cfg_(validated(std::move(config))),
      metres_per_count_(2.0 * std::numbers::pi * cfg_.params.r / cfg_.hardware.ticks_per_rev),
      max_count_(cfg_.hardware.max_count(cfg_.params)),
      backoff_(cfg_.reopen_min) {
  t0_ = now();
  open_port();
}

SerialDrive::~SerialDrive() {
  if (!port_.is_open()) return;
  out_size_ = 0;
  send(CommandFrame{static_cast<std::uint16_t>(command_seq_ + 1), 0, 0, 0});
}

std::int16_t SerialDrive::to_count(double torque) const {
  if (!std::isfinite(torque)) return 0;
  const double c = std::round(torque / cfg_.hardware.torque_per_count);
  return static_cast<std::int16_t>(std::clamp(c, -1.0 * max_count_, 1.0 * max_count_));
}

void SerialDrive::open_port() {
  const std::string err = port_.open(cfg_.path, cfg_.baud);
  if (!err.empty()) {
    if (err != port_error_) port_error_ = err;
    ++stats_.open_failures;
    next_open_ = elapsed_ + backoff_;
    backoff_ = std::min(2 * backoff_, cfg_.reopen_max);
    return;
  }
  ++stats_.opens;
  port_error_.clear();
  backoff_ = cfg_.reopen_min;
  splitter_.reset();
  info_.reset();
  mismatch_.clear();
  frame_since_open_ = false;
  opened_at_ = elapsed_;
  lag_run_ = 0;
  out_size_ = 0;
  send(InfoRequestFrame{});
  info_due_ = elapsed_ + cfg_.info_every;
}

void SerialDrive::close_port(const std::string& why, bool backoff) {
  port_.close();
  ++stats_.closes;
  port_error_ = cfg_.path + ": " + why;
  next_open_ = elapsed_ + (backoff ? backoff_ : 0.0);
}

void SerialDrive::send(const Frame& frame) {
  if (!port_.is_open()) return;
  const WireFrame w = encode(frame);
  if (out_size_ > 0) {  // the tail of a frame the port did not take: finish it first
    const PortIo io = port_.write({out_.data(), out_size_});
    if (io.closed) return close_port(std::string("write: ") + std::strerror(io.error), true);
    std::memmove(out_.data(), out_.data() + io.bytes, out_size_ - io.bytes);
    out_size_ -= io.bytes;
    if (out_size_ > 0) {
      if (std::holds_alternative<CommandFrame>(frame)) ++stats_.commands_dropped;
      return;
    }
  }
  const PortIo io = port_.write(w.view());
  if (io.closed) return close_port(std::string("write: ") + std::strerror(io.error), true);
  if (io.bytes == 0) {
    if (std::holds_alternative<CommandFrame>(frame)) ++stats_.commands_dropped;
    return;
  }
  if (io.bytes < w.size) {
    out_size_ = w.size - io.bytes;
    std::memcpy(out_.data(), w.bytes.data() + io.bytes, out_size_);
  }
  if (const auto* c = std::get_if<CommandFrame>(&frame))
    ++stats_.commands, stats_.last_command_seq = c->seq;
}

void SerialDrive::apply(const control::WheelTorques& tau) {
  if (!port_.is_open()) return;
  CommandFrame c;
  c.seq = ++command_seq_;
  c.flags = faulted_ ? 0 : kFlagEnable;
  c.right = faulted_ ? 0 : to_count(tau.right);
  c.left = faulted_ ? 0 : to_count(tau.left);
  send(c);
}

DriveReading SerialDrive::read(double) {
  elapsed_ = now();
  if (!port_.is_open() && elapsed_ >= next_open_) open_port();
  poll();
  if (port_.is_open()) {
    if (elapsed_ - std::max(last_frame_at_, opened_at_) > cfg_.reopen_after) {
      close_port("silent", false);  // a wedged adapter: reopen at once, still counting silence
      open_port();
    } else if (!info_ && elapsed_ >= info_due_) {
      send(InfoRequestFrame{});
      info_due_ = elapsed_ + cfg_.info_every;
    }
  }
  DriveReading r;
  r.wheels = pending_;
  pending_ = {};
  r.v = v_;
  r.omega = omega_;
  r.status = status();
  faulted_ = r.fault();
  return r;
}

void SerialDrive::poll() {
  if (port_.is_open() && drain()) last_frame_at_ = now();
}

double SerialDrive::now() const {
  if (cfg_.clock) return cfg_.clock() - t0_;
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec) - t0_;
}

bool SerialDrive::drain() {
  std::array<std::uint8_t, 512> buf;
  bool got = false;
  for (std::size_t total = 0; total < 64 * 1024 && port_.is_open();) {
    const PortIo io = port_.read(buf);
    if (io.closed) {
      close_port(io.error ? std::strerror(io.error) : "end of file (hung up)", true);
      break;
    }
    if (io.bytes == 0) break;
    total += io.bytes;
    splitter_.feed({buf.data(), io.bytes},
                   [&](const DecodedFrame& d) { got = on_frame(d) || got; });
  }
  if (got) update_velocity();
  return got;
}

bool SerialDrive::on_frame(const DecodedFrame& d) {
  note_frame(!d.ok());
  if (!d.ok()) return ++stats_.bad_frames, false;
  if (const auto* e = std::get_if<EncoderFrame>(&d.frame)) return on_encoder(*e), true;
  if (const auto* i = std::get_if<InfoFrame>(&d.frame)) on_info(*i);
  return false;  // a host → board frame echoed back: ignored
}

void SerialDrive::note_frame(bool bad) {
  const std::size_t n = static_cast<std::size_t>(cfg_.error_window);
  window_bad_ += (bad ? 1 : 0) - window_[window_pos_];
  window_[window_pos_] = bad ? 1 : 0;
  window_pos_ = (window_pos_ + 1) % n;
  if (bad) {
    good_run_ = 0;
    if (window_bad_ >= cfg_.error_burst) burst_ = true;
  } else if (burst_ && ++good_run_ >= cfg_.clear_frames) {
    burst_ = false;
    window_.fill(0);
    window_bad_ = 0;
  }
}

void SerialDrive::on_info(const InfoFrame& f) {
  ++stats_.info_frames;
  info_ = f;
  char buf[160];
  mismatch_.clear();
  if (f.protocol_version != kProtocolVersion) {
    std::snprintf(buf, sizeof buf, "the board speaks protocol version %u, this daemon %u",
                  f.protocol_version, kProtocolVersion);
    mismatch_ = buf;
  } else if (static_cast<long>(f.ticks_per_rev) != cfg_.hardware.ticks_per_rev) {
    std::snprintf(buf, sizeof buf, "the board counts %u ticks/rev, the robot file says %d",
                  f.ticks_per_rev, cfg_.hardware.ticks_per_rev);
    mismatch_ = buf;
  } else if (f.torque_per_count != 0 &&
             std::abs(f.torque_per_count - cfg_.hardware.torque_per_count) >
                 1e-5 * cfg_.hardware.torque_per_count) {
    std::snprintf(buf, sizeof buf, "the board takes %g N m per count, the robot file says %g",
                  static_cast<double>(f.torque_per_count), cfg_.hardware.torque_per_count);
    mismatch_ = buf;
  } else if (f.watchdog_ms == 0 || f.watchdog_ms > 100) {
    std::snprintf(buf, sizeof buf, "the board's command watchdog is %u ms (must be 1..100)",
                  f.watchdog_ms);
    mismatch_ = buf;
  }
}

void SerialDrive::on_encoder(const EncoderFrame& f) {
  ++stats_.encoder_frames;
  frame_since_open_ = true;
  if (have_seq_) {
    const auto gap = static_cast<std::uint16_t>(f.seq - last_seq_ - 1);
    if (gap != 0 && gap < 0x8000) stats_.lost_frames += gap;
  }
  have_seq_ = true;
  last_seq_ = f.seq;
  stats_.last_encoder_seq = f.seq;
  if (!have_counts_ || f.boot_id != boot_id_) {
    // First frame, or the board restarted: its counts start a new baseline. The motion
    // between the last frame before and this one is lost to odometry.
    if (have_counts_) ++stats_.board_resets;
    have_counts_ = true;
    boot_id_ = f.boot_id;
    history_size_ = 0;
  } else {
    // Counts and time wrap modulo 2³²: the difference as a signed 32-bit number is right
    // while the wheels turn less than 2³¹ counts between two frames.
    const auto dr = static_cast<std::int32_t>(static_cast<std::uint32_t>(f.right) -
                                              static_cast<std::uint32_t>(last_right_));
    const auto dl = static_cast<std::int32_t>(static_cast<std::uint32_t>(f.left) -
                                              static_cast<std::uint32_t>(last_left_));
    now_.t_us += static_cast<std::uint32_t>(f.time_us - last_time_us_);
    now_.right += dr;
    now_.left += dl;
    pending_.right += dr * metres_per_count_;
    pending_.left += dl * metres_per_count_;
  }
  last_right_ = f.right, last_left_ = f.left, last_time_us_ = f.time_us;
  history_[history_head_] = now_;
  history_head_ = (history_head_ + 1) % history_.size();
  history_size_ = std::min(history_size_ + 1, history_.size());
  board_status_ = f.status;
  const auto lag = static_cast<std::uint16_t>(command_seq_ - f.command_seq);
  lag_run_ = lag > cfg_.command_lag && lag < 0x8000 ? lag_run_ + 1 : 0;
}

void SerialDrive::update_velocity() {
  if (history_size_ < 2) return;
  auto at = [&](std::size_t back) -> const Sample& {  // 0 = newest
    return history_[(history_head_ + history_.size() - 1 - back) % history_.size()];
  };
  const Sample& n = at(0);
  const auto window_us = static_cast<std::int64_t>(cfg_.velocity_window * 1e6);
  std::size_t k = 1;
  while (k + 1 < history_size_ && n.t_us - at(k + 1).t_us <= window_us) ++k;
  const Sample& o = at(k);
  if (n.t_us <= o.t_us) return;
  const double span = static_cast<double>(n.t_us - o.t_us) * 1e-6;
  const double dr = static_cast<double>(n.right - o.right) * metres_per_count_;
  const double dl = static_cast<double>(n.left - o.left) * metres_per_count_;
  v_ = (dr + dl) / 2.0 / span;
  omega_ = (dr - dl) / (2.0 * cfg_.params.l) / span;
}

DriveStatus SerialDrive::status() const {
  if (!port_.is_open()) return DriveStatus::kPortClosed;
  if (!mismatch_.empty()) return DriveStatus::kBoardRefused;
  if (burst_) return DriveStatus::kBadFrameBurst;
  if (elapsed_ - last_frame_at_ > cfg_.silence_timeout) return DriveStatus::kSilent;
  if (!frame_since_open_) return DriveStatus::kNoEncoderFrame;
  if (!info_) return DriveStatus::kNoInfo;
  if (board_status_ & kStatusBoardFault) return DriveStatus::kBoardFault;
  if (lag_run_ >= cfg_.lag_frames) return DriveStatus::kCommandsLost;
  return DriveStatus::kOk;
}

std::string SerialDrive::describe(DriveStatus status) const {
  char buf[96];
  switch (status) {
    case DriveStatus::kOk:
      return {};
    case DriveStatus::kPortClosed:
      return "serial port closed (" + port_error_ + ")";
    case DriveStatus::kBoardRefused:
      return mismatch_;
    case DriveStatus::kBadFrameBurst:
      std::snprintf(buf, sizeof buf, "burst of bad frames (CRC errors): %d of the last %d",
                    cfg_.error_burst, cfg_.error_window);
      return buf;
    case DriveStatus::kSilent:
      std::snprintf(buf, sizeof buf, "no encoder frame for more than %.0f ms",
                    cfg_.silence_timeout * 1e3);
      return buf;
    case DriveStatus::kNoEncoderFrame:
      return "waiting for the board's first encoder frame";
    case DriveStatus::kNoInfo:
      return "waiting for the board's INFO frame";
    case DriveStatus::kBoardFault:
      return "the board reports a fault";
    case DriveStatus::kCommandsLost:
      return "commands do not reach the board (no COMMAND echo)";
  }
  return "unknown drive status";
}

}  // namespace testbed::robot
