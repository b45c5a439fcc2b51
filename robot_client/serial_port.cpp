#include "robot_client/serial_port.h"

#include <fcntl.h>
#include <sys/file.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace testbed::robot {
namespace {

constexpr std::pair<int, speed_t> kBauds[] = {
    {9600, B9600},       {19200, B19200},     {38400, B38400},     {57600, B57600},
    {115200, B115200},   {230400, B230400},   {460800, B460800},   {500000, B500000},
    {576000, B576000},   {921600, B921600},   {1000000, B1000000}, {1152000, B1152000},
    {1500000, B1500000}, {2000000, B2000000}, {2500000, B2500000}, {3000000, B3000000},
    {3500000, B3500000}, {4000000, B4000000},
};

bool speed_of(int baud, speed_t& out) {
  for (const auto& [b, s] : kBauds)
    if (b == baud) return out = s, true;
  return false;
}

bool gone(int e) { return e == EIO || e == ENXIO || e == ENODEV || e == EPIPE || e == EBADF; }

}  // namespace

bool supported_baud(int baud) {
  speed_t s;
  return speed_of(baud, s);
}

std::string SerialPort::open(const std::string& path, int baud) {
  close();
  speed_t speed;
  if (!speed_of(baud, speed)) return path + ": unsupported baud rate " + std::to_string(baud);
  const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return path + ": " + std::strerror(errno);
  auto fail = [&](const char* what) {
    const std::string why = path + ": " + what + ": " + std::strerror(errno);
    ::close(fd);
    return why;
  };
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    if (errno != EWOULDBLOCK) return fail("flock");
    ::close(fd);
    return path + ": in use by another process";
  }
  termios t{};
  if (::tcgetattr(fd, &t) != 0) return fail("not a serial port");
  ::cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);
  // VMIN 1 with O_NONBLOCK: no data reads EAGAIN, so that 0 means end of file (hung up).
  // (VMIN 0 would read 0 for "nothing yet" too.)
  t.c_cc[VMIN] = 1;
  t.c_cc[VTIME] = 0;
  if (::cfsetispeed(&t, speed) != 0 || ::cfsetospeed(&t, speed) != 0) return fail("cfsetspeed");
  if (::tcsetattr(fd, TCSANOW, &t) != 0) return fail("tcsetattr");
  ::tcflush(fd, TCIOFLUSH);  // whatever queued while nobody listened is stale
  fd_ = fd;
  return {};
}

void SerialPort::close() {
  if (fd_ < 0) return;
  ::flock(fd_, LOCK_UN);
  ::close(fd_);
  fd_ = -1;
}

PortIo SerialPort::read(std::span<std::uint8_t> buf) {
  PortIo io;
  if (fd_ < 0) return io.closed = true, io;
  const ssize_t n = ::read(fd_, buf.data(), buf.size());
  if (n > 0)
    io.bytes = static_cast<std::size_t>(n);
  else if (n == 0)
    io.closed = !buf.empty();  // end of file: the far end hung up
  else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
    io.closed = true, io.error = errno;
  return io;
}

PortIo SerialPort::write(std::span<const std::uint8_t> buf) {
  PortIo io;
  if (fd_ < 0) return io.closed = true, io;
  const ssize_t n = ::write(fd_, buf.data(), buf.size());
  if (n >= 0)
    io.bytes = static_cast<std::size_t>(n);
  else if (gone(errno))
    io.closed = true, io.error = errno;
  return io;
}

}  // namespace testbed::robot
