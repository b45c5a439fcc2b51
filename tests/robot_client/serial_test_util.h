// Shared by the tests of the serial drive and the board emulator: a scripted board on a raw
// pseudo-terminal (exact frames, for the cases the emulator does not produce), a temporary
// folder, and bounded waits for bytes in flight through a pty (the kernel hands them over
// asynchronously). The waits are hang guards, never timing assertions.
#pragma once

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "robot_client/serial_protocol.h"

namespace testbed::robot::test {

inline constexpr auto kGuard = std::chrono::seconds(5);

// Polls f until it returns true or the guard runs out; returns f().
inline bool wait_until(const std::function<bool()>& f, std::chrono::milliseconds guard = kGuard) {
  const auto end = std::chrono::steady_clock::now() + guard;
  while (!f()) {
    if (std::chrono::steady_clock::now() > end) return f();
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  return true;
}

class TempDir {
 public:
  explicit TempDir(const std::string& name)
      : path_(std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// The board side of a pty, written frame by frame by the test.
class FakeBoard {
 public:
  FakeBoard() {
    master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0)
      throw std::runtime_error("posix_openpt");
    path_ = ::ptsname(master_);
    hold_ = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
    termios t{};
    ::tcgetattr(hold_, &t);
    ::cfmakeraw(&t);
    ::tcsetattr(hold_, TCSANOW, &t);
  }
  ~FakeBoard() { hang_up(); }
  const std::string& path() const { return path_; }

  void send(const serial::Frame& f, std::uint16_t crc_xor = 0) {
    const serial::WireFrame w = serial::encode(f, crc_xor);
    raw({w.bytes.begin(), w.bytes.begin() + static_cast<long>(w.size)});
  }
  void raw(const std::vector<std::uint8_t>& bytes) {
    if (::write(master_, bytes.data(), bytes.size()) != static_cast<ssize_t>(bytes.size()))
      throw std::runtime_error("FakeBoard: short write");
  }
  // What the host sent so far, decoded.
  std::vector<serial::Frame> received() {
    std::array<std::uint8_t, 256> buf;
    for (ssize_t n; (n = ::read(master_, buf.data(), buf.size())) > 0;)
      splitter_.feed({buf.data(), static_cast<std::size_t>(n)}, [&](const serial::DecodedFrame& d) {
        if (d.ok()) frames_.push_back(d.frame);
      });
    return frames_;
  }
  std::vector<serial::CommandFrame> commands() {
    std::vector<serial::CommandFrame> out;
    for (const auto& f : received())
      if (const auto* c = std::get_if<serial::CommandFrame>(&f)) out.push_back(*c);
    return out;
  }
  int info_requests() {
    int n = 0;
    for (const auto& f : received()) n += std::holds_alternative<serial::InfoRequestFrame>(f);
    return n;
  }
  void hang_up() {
    if (master_ >= 0) ::close(master_);
    if (hold_ >= 0) ::close(hold_);
    master_ = hold_ = -1;
  }

 private:
  int master_ = -1, hold_ = -1;
  std::string path_;
  serial::FrameSplitter splitter_;
  std::vector<serial::Frame> frames_;
};

}  // namespace testbed::robot::test
