// robot_client/serial_port.*: raw non-blocking IO on a pty, the advisory lock that keeps two
// daemons off one board, and a hung-up far end.
#include "robot_client/serial_port.h"

#include <gtest/gtest.h>

#include "tests/robot_client/serial_test_util.h"

namespace testbed::robot {
namespace {

using test::FakeBoard;
using test::wait_until;

TEST(SerialPort, ReadsNothingWithoutBlockingAndThenTheBytesSent) {
  FakeBoard board;
  SerialPort port;
  ASSERT_EQ(port.open(board.path(), 115200), "");
  std::array<std::uint8_t, 16> buf{};
  const PortIo none = port.read(buf);
  EXPECT_EQ(none.bytes, 0u);
  EXPECT_FALSE(none.closed);
  board.raw({0x01, 0x00, 0x0A, 0x0D, 0x11, 0x13});  // NUL, LF, CR, XON, XOFF: raw, untouched
  std::vector<std::uint8_t> got;
  ASSERT_TRUE(wait_until([&] {
    const PortIo io = port.read(buf);
    got.insert(got.end(), buf.begin(), buf.begin() + static_cast<long>(io.bytes));
    return got.size() >= 6;
  }));
  EXPECT_EQ(got, (std::vector<std::uint8_t>{0x01, 0x00, 0x0A, 0x0D, 0x11, 0x13}));
  const std::array<std::uint8_t, 3> out{0x0A, 0x00, 0x0D};
  EXPECT_EQ(port.write(out).bytes, 3u);
}

TEST(SerialPort, ASecondOpenOfTheSamePortIsRefused) {
  FakeBoard board;
  SerialPort a, b;
  ASSERT_EQ(a.open(board.path(), 115200), "");
  EXPECT_EQ(b.open(board.path(), 115200), board.path() + ": in use by another process");
  EXPECT_FALSE(b.is_open());
  a.close();
  EXPECT_EQ(b.open(board.path(), 115200), "") << "free again once closed";
}

TEST(SerialPort, AHungUpFarEndReadsAsClosed) {
  FakeBoard board;
  SerialPort port;
  ASSERT_EQ(port.open(board.path(), 115200), "");
  board.hang_up();
  std::array<std::uint8_t, 16> buf{};
  EXPECT_TRUE(port.read(buf).closed);
  const std::array<std::uint8_t, 1> out{0x42};
  EXPECT_TRUE(port.write(out).closed);
}

TEST(SerialPort, BadPathsAndRatesSayWhy) {
  SerialPort port;
  EXPECT_EQ(port.open("/nonexistent/ttyUSB0", 115200),
            "/nonexistent/ttyUSB0: No such file or directory");
  FakeBoard board;
  EXPECT_EQ(port.open(board.path(), 12345), board.path() + ": unsupported baud rate 12345");
  EXPECT_TRUE(supported_baud(9600));
  EXPECT_TRUE(supported_baud(4000000));
  EXPECT_FALSE(supported_baud(0));
  std::array<std::uint8_t, 4> buf{};
  EXPECT_TRUE(port.read(buf).closed) << "a port that is not open";
}

}  // namespace
}  // namespace testbed::robot
