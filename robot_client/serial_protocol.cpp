#include "robot_client/serial_protocol.h"

#include <bit>
#include <type_traits>

namespace testbed::robot::serial {
namespace {

// Little-endian field writer/reader over a fixed payload.
struct Out {
  std::uint8_t* p;
  template <class T>
  Out& put(T v) {
    using U = std::make_unsigned_t<std::conditional_t<std::is_same_v<T, float>, std::int32_t, T>>;
    const U u = std::bit_cast<U>(v);
    for (std::size_t i = 0; i < sizeof(U); ++i) *p++ = static_cast<std::uint8_t>(u >> (8 * i));
    return *this;
  }
};

struct In {
  const std::uint8_t* p;
  template <class T>
  In& get(T& v) {
    using U = std::make_unsigned_t<std::conditional_t<std::is_same_v<T, float>, std::int32_t, T>>;
    U u = 0;
    for (std::size_t i = 0; i < sizeof(U); ++i)
      u = static_cast<U>(u | (static_cast<U>(*p++) << (8 * i)));
    v = std::bit_cast<T>(u);
    return *this;
  }
};

std::size_t payload(const Frame& frame, std::uint8_t* p) {
  return std::visit(
      [p](const auto& f) -> std::size_t {
        using F = std::decay_t<decltype(f)>;
        Out o{p};
        if constexpr (std::is_same_v<F, CommandFrame>) {
          o.put(static_cast<std::uint8_t>(FrameType::kCommand))
              .put(f.seq)
              .put(f.flags)
              .put(f.right)
              .put(f.left);
          return kCommandPayload;
        } else if constexpr (std::is_same_v<F, InfoRequestFrame>) {
          o.put(static_cast<std::uint8_t>(FrameType::kInfoRequest));
          return kInfoRequestPayload;
        } else if constexpr (std::is_same_v<F, EncoderFrame>) {
          o.put(static_cast<std::uint8_t>(FrameType::kEncoder))
              .put(f.seq)
              .put(f.time_us)
              .put(f.right)
              .put(f.left);
          o.put(f.status).put(f.command_seq).put(f.boot_id);
          return kEncoderPayload;
        } else {
          o.put(static_cast<std::uint8_t>(FrameType::kInfo))
              .put(f.protocol_version)
              .put(f.firmware_version);
          o.put(f.ticks_per_rev).put(f.encoder_rate_hz).put(f.watchdog_ms).put(f.boot_id);
          o.put(f.torque_per_count);
          return kInfoPayload;
        }
      },
      frame);
}

}  // namespace

std::uint16_t crc16(std::span<const std::uint8_t> data) {
  std::uint16_t crc = 0xFFFF;
  for (const std::uint8_t b : data) {
    crc = static_cast<std::uint16_t>(crc ^ (b << 8));
    for (int i = 0; i < 8; ++i)
      crc = static_cast<std::uint16_t>(crc & 0x8000 ? (crc << 1) ^ 0x1021 : crc << 1);
  }
  return crc;
}

std::size_t cobs_encode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out) {
  if (out.size() < in.size() + in.size() / 254 + 1) return 0;
  std::size_t n = 1, code_at = 0;
  std::uint8_t code = 1;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const std::uint8_t b = in[i];
    if (b != 0) {
      out[n++] = b;
      ++code;
    }
    if (b == 0 || code == 0xFF) {  // a zero, or a full block of 254 bytes: close the block
      out[code_at] = code;
      code = 1;
      code_at = n;
      if (b == 0 || i + 1 < in.size()) ++n;
    }
  }
  if (code_at < n) out[code_at] = code;  // else the input ended with a full block
  return n;
}

std::optional<std::size_t> cobs_decode(std::span<const std::uint8_t> in,
                                       std::span<std::uint8_t> out) {
  std::size_t i = 0, n = 0;
  while (i < in.size()) {
    const std::uint8_t code = in[i++];
    if (code == 0) return std::nullopt;
    for (std::uint8_t k = 1; k < code; ++k) {
      if (i >= in.size() || in[i] == 0 || n >= out.size()) return std::nullopt;
      out[n++] = in[i++];
    }
    if (code != 0xFF && i < in.size()) {
      if (n >= out.size()) return std::nullopt;
      out[n++] = 0;
    }
  }
  return n;
}

WireFrame encode(const Frame& frame, std::uint16_t crc_xor) {
  std::array<std::uint8_t, kMaxPayload + 2> raw{};
  std::size_t n = payload(frame, raw.data());
  const std::uint16_t crc = crc16({raw.data(), n}) ^ crc_xor;
  raw[n++] = static_cast<std::uint8_t>(crc & 0xFF);
  raw[n++] = static_cast<std::uint8_t>(crc >> 8);
  WireFrame w;
  w.size = cobs_encode({raw.data(), n}, w.bytes);
  w.bytes[w.size++] = kDelimiter;
  return w;
}

const char* to_string(FrameError e) {
  switch (e) {
    case FrameError::kNone:
      return "ok";
    case FrameError::kCobs:
      return "bad COBS";
    case FrameError::kTooShort:
      return "too short";
    case FrameError::kTooLong:
      return "too long";
    case FrameError::kBadCrc:
      return "bad CRC";
    case FrameError::kUnknownType:
      return "unknown type";
    case FrameError::kBadLength:
      return "bad length";
  }
  return "?";
}

DecodedFrame decode(std::span<const std::uint8_t> encoded) {
  DecodedFrame d;
  if (encoded.size() > kMaxEncoded) return d.error = FrameError::kTooLong, d;
  std::array<std::uint8_t, kMaxEncoded> raw{};
  const auto n = cobs_decode(encoded, raw);
  if (!n) return d.error = FrameError::kCobs, d;
  if (*n < 3) return d.error = FrameError::kTooShort, d;
  const std::size_t len = *n - 2;
  const std::uint16_t crc = static_cast<std::uint16_t>(raw[len] | (raw[len + 1] << 8));
  if (crc16({raw.data(), len}) != crc) return d.error = FrameError::kBadCrc, d;
  In in{raw.data() + 1};
  auto sized = [&](std::size_t want) {
    if (len != want) d.error = FrameError::kBadLength;
    return len == want;
  };
  switch (static_cast<FrameType>(raw[0])) {
    case FrameType::kCommand:
      if (CommandFrame f; sized(kCommandPayload)) {
        in.get(f.seq).get(f.flags).get(f.right).get(f.left);
        d.frame = f;
      }
      return d;
    case FrameType::kInfoRequest:
      if (sized(kInfoRequestPayload)) d.frame = InfoRequestFrame{};
      return d;
    case FrameType::kEncoder:
      if (EncoderFrame f; sized(kEncoderPayload)) {
        in.get(f.seq).get(f.time_us).get(f.right).get(f.left).get(f.status).get(f.command_seq);
        in.get(f.boot_id);
        d.frame = f;
      }
      return d;
    case FrameType::kInfo:
      if (InfoFrame f; sized(kInfoPayload)) {
        in.get(f.protocol_version).get(f.firmware_version).get(f.ticks_per_rev);
        in.get(f.encoder_rate_hz).get(f.watchdog_ms).get(f.boot_id).get(f.torque_per_count);
        d.frame = f;
      }
      return d;
  }
  d.error = FrameError::kUnknownType;
  return d;
}

}  // namespace testbed::robot::serial
