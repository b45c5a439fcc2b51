// The serial protocol between the robot daemon and a motor board (docs/hardware.md, byte by
// byte): frames of one type byte and a fixed little-endian body, protected by CRC-16/CCITT-FALSE,
// COBS-encoded and ended by one 0x00 byte. Pure functions and a streaming frame splitter; no IO.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <variant>

namespace testbed::robot::serial {

inline constexpr std::uint8_t kProtocolVersion = 1;
inline constexpr std::uint8_t kDelimiter = 0x00;

enum class FrameType : std::uint8_t {
  kCommand = 0x01,      // host → board
  kInfoRequest = 0x02,  // host → board
  kEncoder = 0x81,      // board → host
  kInfo = 0x82,         // board → host
};

// COMMAND flags.
inline constexpr std::uint8_t kFlagEnable =
    0x01;  // 0: motors off (zero torque), whatever the values

// ENCODER status bits:
//   kStatusWatchdog    no valid COMMAND for 100 ms: motors zero
//   kStatusEnabled     motors driven with the last command
//   kStatusRxError     the board dropped a bad frame since the last ENCODER
//   kStatusBoardFault  board-specific fault (overcurrent, e-stop, ...)
//   kStatusClamped     the last command exceeded the board's limit
inline constexpr std::uint8_t kStatusWatchdog = 0x01;
inline constexpr std::uint8_t kStatusEnabled = 0x02;
inline constexpr std::uint8_t kStatusRxError = 0x04;
inline constexpr std::uint8_t kStatusBoardFault = 0x08;
inline constexpr std::uint8_t kStatusClamped = 0x10;

// Host → board, once per control period.
struct CommandFrame {
  std::uint16_t seq = 0;   // +1 per COMMAND, wraps
  std::uint8_t flags = 0;  // kFlagEnable
  std::int16_t right = 0;  // right wheel command [counts of torque_per_count N m]
  std::int16_t left = 0;   // left wheel command [counts]
};

// Host → board: asks for an INFO frame.
struct InfoRequestFrame {};

// Board → host, at the board's encoder rate (200 Hz recommended).
struct EncoderFrame {
  std::uint16_t seq = 0;          // +1 per ENCODER frame, wraps
  std::uint32_t time_us = 0;      // board clock when the counts were latched [µs], wraps
  std::int32_t right = 0;         // cumulative right wheel count, wraps modulo 2³²
  std::int32_t left = 0;          // cumulative left wheel count, wraps modulo 2³²
  std::uint8_t status = 0;        // kStatus* bits
  std::uint16_t command_seq = 0;  // seq of the last COMMAND the board applied
  std::uint32_t boot_id = 0;      // random at power-up: counts restart when it changes
};

// Board → host, the reply to INFO_REQUEST.
struct InfoFrame {
  std::uint8_t protocol_version = kProtocolVersion;
  std::uint16_t firmware_version = 0;  // board-defined
  std::uint32_t ticks_per_rev = 0;     // encoder counts per wheel revolution
  std::uint16_t encoder_rate_hz = 0;   // ENCODER frames per second
  std::uint16_t watchdog_ms = 0;       // command watchdog [ms]; must be ≤ 100
  std::uint32_t boot_id = 0;           // as in ENCODER
  float torque_per_count = 0;          // [N m per command count]; 0 = not reported
};

using Frame = std::variant<CommandFrame, InfoRequestFrame, EncoderFrame, InfoFrame>;

// Payload sizes (type byte + body, without the CRC).
inline constexpr std::size_t kCommandPayload = 8;
inline constexpr std::size_t kInfoRequestPayload = 1;
inline constexpr std::size_t kEncoderPayload = 22;
inline constexpr std::size_t kInfoPayload = 20;
inline constexpr std::size_t kMaxPayload = 22;
// Largest encoded frame: COBS of payload + CRC (at most 1 byte overhead below 254 bytes),
// without the delimiter.
inline constexpr std::size_t kMaxEncoded = kMaxPayload + 2 + 1;

// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor.
// crc16("123456789") = 0x29B1.
std::uint16_t crc16(std::span<const std::uint8_t> data);

// Consistent Overhead Byte Stuffing. cobs_encode writes at most
// in.size() + in.size() / 254 + 1 bytes and returns the count (0 if `out` is too small).
// The output contains no 0x00.
std::size_t cobs_encode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out);
// nullopt on a 0x00 inside, a code byte running past the end, or `out` too small.
std::optional<std::size_t> cobs_decode(std::span<const std::uint8_t> in,
                                       std::span<std::uint8_t> out);

// One frame on the wire: COBS(payload ‖ crc16 little-endian) followed by 0x00.
struct WireFrame {
  std::array<std::uint8_t, kMaxEncoded + 1> bytes{};
  std::size_t size = 0;
  std::span<const std::uint8_t> view() const { return {bytes.data(), size}; }
};

// crc_xor ≠ 0 corrupts the CRC (fault injection in the board emulator and tests).
WireFrame encode(const Frame& frame, std::uint16_t crc_xor = 0);

enum class FrameError : std::uint8_t {
  kNone = 0,
  kCobs,      // not valid COBS
  kTooShort,  // fewer than 3 bytes after COBS (type + CRC)
  kTooLong,   // longer than any frame
  kBadCrc,
  kUnknownType,
  kBadLength,  // the body's length does not match its type
};
const char* to_string(FrameError e);

struct DecodedFrame {
  FrameError error = FrameError::kNone;
  Frame frame;
  bool ok() const { return error == FrameError::kNone; }
};

// Decodes the bytes between two delimiters (COBS-encoded, without the 0x00).
DecodedFrame decode(std::span<const std::uint8_t> encoded);

// Splits a byte stream at 0x00 and decodes each frame. Empty frames (0x00 0x00) are
// skipped: a sender may put extra delimiters anywhere. Overlong input is dropped up to the
// next delimiter and reported as kTooLong. No allocation.
class FrameSplitter {
 public:
  template <class OnFrame>  // void(const DecodedFrame&)
  void feed(std::span<const std::uint8_t> bytes, OnFrame&& on_frame) {
    for (const std::uint8_t b : bytes) {
      if (b != kDelimiter) {
        if (size_ < buf_.size())
          buf_[size_++] = b;
        else
          overflow_ = true;
        continue;
      }
      if (overflow_) {
        DecodedFrame d;
        d.error = FrameError::kTooLong;
        on_frame(d);
      } else if (size_ > 0) {
        on_frame(decode({buf_.data(), size_}));
      }
      size_ = 0;
      overflow_ = false;
    }
  }
  // Forgets a partial frame (after the port was reopened).
  void reset() { size_ = 0, overflow_ = false; }

 private:
  std::array<std::uint8_t, kMaxEncoded> buf_{};
  std::size_t size_ = 0;
  bool overflow_ = false;
};

}  // namespace testbed::robot::serial
