#include "robot_client/board_emulator.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numbers>
#include <stdexcept>

namespace testbed::robot {

using namespace serial;

namespace {

std::runtime_error sys_error(const std::string& what) {
  return std::runtime_error(what + ": " + std::strerror(errno));
}

}  // namespace

const char* to_string(BoardFault f) {
  switch (f) {
    case BoardFault::kStall:
      return "stall";
    case BoardFault::kSilence:
      return "silence";
    case BoardFault::kBurst:
      return "burst";
    case BoardFault::kUnplug:
      return "unplug";
  }
  return "?";
}

std::optional<BoardFault> board_fault_from(std::string_view name) {
  for (int i = 0; i < kBoardFaults; ++i)
    if (name == to_string(static_cast<BoardFault>(i))) return static_cast<BoardFault>(i);
  return std::nullopt;
}

void BoardConfig::validate() const {
  auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(what);
  };
  params.validate();
  hardware.validate(params);
  require(std::isfinite(zeta), "zeta: must be finite");
  require(plant_rate >= encoder_rate && plant_rate <= 100'000,
          "plant_rate: must be in encoder_rate..100000");
  require(encoder_rate > 0 && encoder_rate <= 10'000, "encoder_rate: must be in (0, 10000]");
  require(watchdog > 0 && watchdog <= 0.1, "watchdog: must be in (0, 0.1] s");
  require(crc_error_rate >= 0 && crc_error_rate <= 1, "crc_error_rate: must be in 0..1");
  require(drop_rate >= 0 && drop_rate <= 1, "drop_rate: must be in 0..1");
  for (const FaultWindow& w : faults)
    require(w.start >= 0 && w.duration > 0, "faults: start >= 0 and duration > 0");
}

BoardEmulator::BoardEmulator(BoardConfig config)
    : cfg_((config.validate(), std::move(config))),
      robot_(cfg_.params, cfg_.start, std::nullopt),
      metres_per_count_(2.0 * std::numbers::pi * cfg_.params.r / cfg_.hardware.ticks_per_rev),
      rng_(cfg_.seed),
      boot_id_(static_cast<std::uint32_t>(rng_())) {
  counts_[0] = counts_[1] = cfg_.initial_count;
  open_pty();
}

BoardEmulator::~BoardEmulator() { close_pty(); }

void BoardEmulator::open_pty() {
  const int m = ::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (m < 0) throw sys_error("posix_openpt");
  std::array<char, 128> name{};
  if (::grantpt(m) != 0 || ::unlockpt(m) != 0 || ::ptsname_r(m, name.data(), name.size()) != 0) {
    const auto e = sys_error("grantpt/unlockpt/ptsname");
    ::close(m);
    throw e;
  }
  ::fcntl(m, F_SETFL, ::fcntl(m, F_GETFL) | O_NONBLOCK);
  // Hold the slave open ourselves: the pty then lives while no daemon has it open, and the
  // master never reads EIO. Raw mode here too (no echo of frames back to the board).
  const int s = ::open(name.data(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (s < 0) {
    const auto e = sys_error(std::string("open ") + name.data());
    ::close(m);
    throw e;
  }
  termios t{};
  ::tcgetattr(s, &t);
  ::cfmakeraw(&t);
  ::tcsetattr(s, TCSANOW, &t);
  master_ = m, slave_keep_ = s, slave_ = name.data();
  splitter_.reset();
  if (!cfg_.link.empty()) {
    struct stat st {};
    if (::lstat(cfg_.link.c_str(), &st) == 0) {
      if (!S_ISLNK(st.st_mode)) {
        close_pty();
        throw std::runtime_error(cfg_.link + ": exists and is not a symbolic link");
      }
      ::unlink(cfg_.link.c_str());
    }
    if (::symlink(slave_.c_str(), cfg_.link.c_str()) != 0) {
      const auto e = sys_error("symlink " + cfg_.link);
      close_pty();
      throw e;
    }
  }
}

void BoardEmulator::close_pty() {
  if (!cfg_.link.empty() && master_ >= 0) ::unlink(cfg_.link.c_str());
  if (master_ >= 0) ::close(master_);
  if (slave_keep_ >= 0) ::close(slave_keep_);
  master_ = slave_keep_ = -1;
}

void BoardEmulator::event(double t, const std::string& what) const {
  if (on_event) on_event(t, what);
}

bool BoardEmulator::chance(double p) {
  if (p <= 0) return false;
  return std::uniform_real_distribution<double>(0.0, 1.0)(rng_) < p;
}

void BoardEmulator::inject(BoardFault kind, double start, double duration) {
  cfg_.faults.push_back({kind, start, duration});
}

control::WheelTorques BoardEmulator::torque() const {
  if (tripped_ || !enabled()) return {};
  const double limit = *cfg_.params.max_torque;
  const double s = cfg_.hardware.torque_per_count;
  return {std::clamp(command_.right * s, -limit, limit),
          std::clamp(command_.left * s, -limit, limit)};
}

void BoardEmulator::update_faults(double now) {
  bool want[kBoardFaults] = {};
  for (const FaultWindow& w : cfg_.faults)
    if (now >= w.start && now < w.start + w.duration) want[static_cast<int>(w.kind)] = true;
  for (int i = 0; i < kBoardFaults; ++i) {
    if (want[i] == active_[i]) continue;
    active_[i] = want[i];
    const auto kind = static_cast<BoardFault>(i);
    event(now, std::string("fault ") + to_string(kind) + (want[i] ? " begins" : " ends"));
    if (kind == BoardFault::kUnplug) {
      if (want[i]) {
        ++stats_.unplugs;
        close_pty();
      } else {
        open_pty();
        event(now, "plugged in again at " + slave_);
      }
    }
  }
}

void BoardEmulator::on_frame(const DecodedFrame& d, double now) {
  if (!d.ok()) {
    ++stats_.bad_frames;
    rx_error_ = true;
    return;
  }
  if (const auto* c = std::get_if<CommandFrame>(&d.frame)) {
    ++stats_.commands;
    const bool was_enabled = enabled();
    command_ = *c;
    last_command_t_ = now;
    const double limit = *cfg_.params.max_torque;
    clamped_ = std::abs(c->right * cfg_.hardware.torque_per_count) > limit ||
               std::abs(c->left * cfg_.hardware.torque_per_count) > limit;
    if (tripped_) {
      tripped_ = false;
      event(now, "COMMAND received: watchdog clear");
    }
    if (enabled() != was_enabled)
      event(now, enabled() ? "host enabled the motors" : "host disabled the motors");
  } else if (std::holds_alternative<InfoRequestFrame>(d.frame)) {
    ++stats_.info_requests;
    InfoFrame info;
    info.firmware_version = cfg_.firmware_version;
    info.ticks_per_rev = static_cast<std::uint32_t>(cfg_.hardware.ticks_per_rev);
    info.encoder_rate_hz = static_cast<std::uint16_t>(std::lround(cfg_.encoder_rate));
    info.watchdog_ms = static_cast<std::uint16_t>(std::lround(cfg_.watchdog * 1e3));
    info.boot_id = boot_id_;
    info.torque_per_count = static_cast<float>(cfg_.hardware.torque_per_count);
    send(info, active_[static_cast<int>(BoardFault::kBurst)] ? 0x5A5A : 0);
  }
}

void BoardEmulator::read_port(double now) {
  if (master_ < 0 || active_[static_cast<int>(BoardFault::kStall)]) return;
  std::array<std::uint8_t, 512> buf;
  for (;;) {
    const ssize_t n = ::read(master_, buf.data(), buf.size());
    if (n <= 0) break;  // EAGAIN: nothing more; EIO cannot happen while we hold the slave
    splitter_.feed({buf.data(), static_cast<std::size_t>(n)},
                   [&](const DecodedFrame& d) { on_frame(d, now); });
  }
}

void BoardEmulator::send(const Frame& f, std::uint16_t crc_xor) {
  if (master_ < 0) return;
  const WireFrame w = encode(f, crc_xor);
  std::array<std::uint8_t, kMaxEncoded + 2> out;
  std::size_t n = 0;
  if (resync_) out[n++] = kDelimiter;
  std::memcpy(out.data() + n, w.bytes.data(), w.size);
  n += w.size;
  const ssize_t k = ::write(master_, out.data(), n);
  if (k < 0) {
    ++stats_.write_full;  // nobody reads: the pty's buffer is full
    return;
  }
  resync_ = static_cast<std::size_t>(k) < n;
  if (std::holds_alternative<EncoderFrame>(f)) ++stats_.frames_sent;
  if (std::holds_alternative<InfoFrame>(f)) ++stats_.info_sent;
}

void BoardEmulator::send_encoder(double now) {
  zeta_total_ += cfg_.zeta;
  for (int w = 0; w < 2; ++w)
    counts_[w] =
        cfg_.initial_count +
        static_cast<std::int64_t>(std::floor((travel_[w] + zeta_total_) / metres_per_count_));
  if (master_ < 0 || active_[static_cast<int>(BoardFault::kStall)]) return;
  EncoderFrame f;
  f.seq = ++frame_seq_;
  f.time_us = static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(now * 1e6)));
  f.right = right_count();
  f.left = left_count();
  f.status = static_cast<std::uint8_t>(
      (tripped_ ? kStatusWatchdog : 0) | (!tripped_ && enabled() ? kStatusEnabled : 0) |
      (rx_error_ ? kStatusRxError : 0) | (clamped_ ? kStatusClamped : 0));
  f.command_seq = command_.seq;
  f.boot_id = boot_id_;
  if (active_[static_cast<int>(BoardFault::kSilence)] || chance(cfg_.drop_rate)) {
    ++stats_.frames_dropped;
    return;
  }
  std::uint16_t crc_xor = 0;
  if (active_[static_cast<int>(BoardFault::kBurst)] || chance(cfg_.crc_error_rate)) {
    crc_xor = 0x5A5A;
    ++stats_.frames_corrupted;
  }
  rx_error_ = false;
  send(f, crc_xor);
}

void BoardEmulator::receive(double now) {
  update_faults(now);
  read_port(now);
}

void BoardEmulator::step(double now) {
  now = std::max(now, now_);
  now_ = now;
  receive(now);
  if (!tripped_ && now - last_command_t_ > cfg_.watchdog + 1e-9) {  // 1 ns: float slack
    tripped_ = true;
    ++stats_.watchdog_trips;
    char buf[96];
    std::snprintf(buf, sizeof buf, "watchdog tripped: no COMMAND for %.0f ms, motors zero",
                  cfg_.watchdog * 1e3);
    event(now, buf);
  }
  const double h = 1.0 / cfg_.plant_rate;
  const control::BodyInputs u = control::to_inputs(cfg_.params, torque());
  while (plant_t_ + h <= now + 1e-9) {
    const sim::SensedPeriod p = robot_.advance(u, h);
    travel_[0] += p.wheels.right;
    travel_[1] += p.wheels.left;
    plant_t_ += h;
  }
  if (now + 1e-9 >= next_frame_) {
    const double period = 1.0 / cfg_.encoder_rate;
    next_frame_ += period;
    if (next_frame_ <= now) next_frame_ = now + period;  // behind (a stall of this process)
    send_encoder(now);
  }
}

}  // namespace testbed::robot
