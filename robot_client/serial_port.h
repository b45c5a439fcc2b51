// A serial port through POSIX termios: raw 8N1, no flow control, no echo, non-blocking. Reads
// and writes never wait; a port that went away (a USB adapter unplugged, the far end of a
// pseudo-terminal closed) shows as `closed` in the result, and the owner reopens it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace testbed::robot {

struct PortIo {
  std::size_t bytes = 0;  // transferred (0: nothing now, the call would block)
  bool closed = false;    // the port is gone: close it and reopen later
  int error = 0;          // errno when closed by an error (0 on end of file)
};

class SerialPort {
 public:
  SerialPort() = default;
  ~SerialPort() { close(); }
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  // Opens `path` (a tty, a pty slave, or a link to one) at `baud`, flushes stale input and
  // takes an advisory lock (flock) so that two daemons cannot share a board. Returns "" on
  // success, else the reason ("/dev/ttyUSB0: No such file or directory").
  std::string open(const std::string& path, int baud);
  void close();
  bool is_open() const { return fd_ >= 0; }
  int fd() const { return fd_; }

  PortIo read(std::span<std::uint8_t> buf);
  PortIo write(std::span<const std::uint8_t> buf);

 private:
  int fd_ = -1;
};

// Baud rates termios knows (9600 to 4000000); false for any other number.
bool supported_baud(int baud);

}  // namespace testbed::robot
