// robot_client/serial_protocol.*: CRC-16/CCITT-FALSE vectors, COBS vectors and round trips,
// the byte layout of each frame (the examples of docs/hardware.md), and what decode rejects.
#include "robot_client/serial_protocol.h"

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

namespace testbed::robot::serial {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes bytes(std::initializer_list<int> v) {
  Bytes b;
  for (int x : v) b.push_back(static_cast<std::uint8_t>(x));
  return b;
}
Bytes range(int from, int to) {  // from..to inclusive
  Bytes b;
  for (int x = from; x <= to; ++x) b.push_back(static_cast<std::uint8_t>(x));
  return b;
}
Bytes cat(Bytes a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

Bytes encoded(const Bytes& in) {
  Bytes out(in.size() + in.size() / 254 + 1);
  const std::size_t n = cobs_encode(in, out);
  EXPECT_GT(n, 0u);
  out.resize(n);
  return out;
}
std::optional<Bytes> decoded(const Bytes& in) {
  Bytes out(in.size() + 1);
  const auto n = cobs_decode(in, out);
  if (!n) return std::nullopt;
  out.resize(*n);
  return out;
}
Bytes wire(const Frame& f, std::uint16_t crc_xor = 0) {
  const WireFrame w = encode(f, crc_xor);
  return {w.bytes.begin(), w.bytes.begin() + static_cast<long>(w.size)};
}
// decode() of a wire frame without its delimiter.
DecodedFrame decode_wire(const Bytes& w) {
  EXPECT_EQ(w.back(), 0x00);
  return decode({w.data(), w.size() - 1});
}

// ---- CRC -------------------------------------------------------------------------------

TEST(Crc16, CcittFalseCheckValue) {
  const std::string s = "123456789";
  EXPECT_EQ(crc16({reinterpret_cast<const std::uint8_t*>(s.data()), s.size()}), 0x29B1);
}

TEST(Crc16, EmptyIsTheInitialValue) { EXPECT_EQ(crc16({}), 0xFFFF); }

TEST(Crc16, DocumentedFrameVectors) {
  EXPECT_EQ(crc16(bytes({0x01, 0x01, 0x00, 0x01, 0xE8, 0x03, 0x18, 0xFC})), 0x98ED);
  EXPECT_EQ(crc16(bytes({0x02})), 0xC1B2);
}

// ---- COBS ------------------------------------------------------------------------------

struct CobsVector {
  Bytes raw, enc;
};

TEST(Cobs, ReferenceVectors) {
  // The examples of Cheshire & Baker's paper as collected on Wikipedia, with the runs of
  // 254 and 255 bytes that end or split a block.
  const std::vector<CobsVector> v = {
      {{}, bytes({0x01})},
      {bytes({0x00}), bytes({0x01, 0x01})},
      {bytes({0x00, 0x00}), bytes({0x01, 0x01, 0x01})},
      {bytes({0x00, 0x11, 0x00}), bytes({0x01, 0x02, 0x11, 0x01})},
      {bytes({0x11, 0x22, 0x00, 0x33}), bytes({0x03, 0x11, 0x22, 0x02, 0x33})},
      {bytes({0x11, 0x22, 0x33, 0x44}), bytes({0x05, 0x11, 0x22, 0x33, 0x44})},
      {bytes({0x11, 0x00, 0x00, 0x00}), bytes({0x02, 0x11, 0x01, 0x01, 0x01})},
      {range(0x01, 0xFE), cat(bytes({0xFF}), range(0x01, 0xFE))},
      {cat(bytes({0x00}), range(0x01, 0xFE)), cat(bytes({0x01, 0xFF}), range(0x01, 0xFE))},
      {range(0x01, 0xFF), cat(cat(bytes({0xFF}), range(0x01, 0xFE)), bytes({0x02, 0xFF}))},
      {cat(range(0x02, 0xFF), bytes({0x00})),
       cat(cat(bytes({0xFF}), range(0x02, 0xFF)), bytes({0x01, 0x01}))},
      {cat(range(0x03, 0xFF), bytes({0x00, 0x01})),
       cat(cat(bytes({0xFE}), range(0x03, 0xFF)), bytes({0x02, 0x01}))},
  };
  for (std::size_t i = 0; i < v.size(); ++i) {
    EXPECT_EQ(encoded(v[i].raw), v[i].enc) << "vector " << i;
    EXPECT_EQ(decoded(v[i].enc), v[i].raw) << "vector " << i;
  }
}

TEST(Cobs, RandomRoundTripsWithZerosAndLongRuns) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 2000; ++trial) {
    const std::size_t n = std::uniform_int_distribution<std::size_t>(0, 700)(rng);
    const int zero_every = std::uniform_int_distribution<int>(1, 400)(rng);  // some have long runs
    Bytes in(n);
    for (auto& b : in)
      b = std::uniform_int_distribution<int>(0, zero_every)(rng) == 0
              ? 0
              : static_cast<std::uint8_t>(std::uniform_int_distribution<int>(1, 255)(rng));
    const Bytes e = encoded(in);
    EXPECT_EQ(std::count(e.begin(), e.end(), 0), 0) << "trial " << trial;
    EXPECT_LE(e.size(), n + n / 254 + 1);
    EXPECT_EQ(decoded(e), in) << "trial " << trial;
  }
}

TEST(Cobs, RunsAroundTheBlockLength) {
  for (std::size_t n : {253u, 254u, 255u, 256u, 508u, 509u}) {
    for (bool trailing_zero : {false, true}) {
      Bytes in(n, 0x42);
      if (trailing_zero) in.push_back(0);
      EXPECT_EQ(decoded(encoded(in)), in) << n << (trailing_zero ? " + 00" : "");
    }
  }
}

TEST(Cobs, DecodeRejectsMalformedInput) {
  EXPECT_FALSE(decoded(bytes({0x03, 0x11})));  // block runs past the end
  EXPECT_FALSE(decoded(bytes({0x02, 0x00})));  // a zero inside
  EXPECT_FALSE(decoded(bytes({0x00})));        // a zero code
  Bytes out(2);
  EXPECT_FALSE(cobs_decode(bytes({0x04, 1, 2, 3}), out));  // output too small
  Bytes small(1);
  EXPECT_EQ(cobs_encode(bytes({1, 2}), small), 0u);
}

// ---- frames ----------------------------------------------------------------------------

TEST(Frames, CommandLayoutIsTheDocumentedExample) {
  const Bytes w = wire(CommandFrame{1, kFlagEnable, 1000, -1000});
  EXPECT_EQ(w, bytes({0x03, 0x01, 0x01, 0x08, 0x01, 0xE8, 0x03, 0x18, 0xFC, 0xED, 0x98, 0x00}));
}

TEST(Frames, InfoRequestLayout) {
  EXPECT_EQ(wire(InfoRequestFrame{}), bytes({0x04, 0x02, 0xB2, 0xC1, 0x00}));
}

TEST(Frames, EncoderLayoutIsTheDocumentedExample) {
  EncoderFrame f;
  f.seq = 7, f.time_us = 5000, f.right = 123456, f.left = -42;
  f.status = kStatusEnabled, f.command_seq = 1, f.boot_id = 0xBB686F68;
  EXPECT_EQ(wire(f),
            bytes({0x03, 0x81, 0x07, 0x03, 0x88, 0x13, 0x01, 0x04, 0x40, 0xE2, 0x01, 0x07, 0xD6,
                   0xFF, 0xFF, 0xFF, 0x02, 0x01, 0x07, 0x68, 0x6F, 0x68, 0xBB, 0x5E, 0x0F, 0x00}));
}

TEST(Frames, InfoLayoutIsTheDocumentedExample) {
  InfoFrame f;
  f.firmware_version = 1, f.ticks_per_rev = 4096, f.encoder_rate_hz = 200, f.watchdog_ms = 100;
  f.boot_id = 0xBB686F68, f.torque_per_count = 0.001f;
  EXPECT_EQ(wire(f),
            bytes({0x04, 0x82, 0x01, 0x01, 0x01, 0x02, 0x10, 0x01, 0x02, 0xC8, 0x02, 0x64,
                   0x0B, 0x68, 0x6F, 0x68, 0xBB, 0x6F, 0x12, 0x83, 0x3A, 0x0D, 0x5E, 0x00}));
}

TEST(Frames, EveryTypeRoundTrips) {
  EncoderFrame e{65535, 0xFFFFFFFF, INT32_MIN, INT32_MAX, 0xFF, 0, 0};  // zeros and extremes
  InfoFrame i{1, 0xFFFF, 0, 0, 0, 0x00010000, -0.0f};
  CommandFrame c{0, 0, INT16_MIN, 0};
  for (const Frame& f : {Frame{c}, Frame{InfoRequestFrame{}}, Frame{e}, Frame{i}}) {
    const DecodedFrame d = decode_wire(wire(f));
    ASSERT_TRUE(d.ok()) << to_string(d.error);
    ASSERT_EQ(d.frame.index(), f.index());
  }
  const auto de = std::get<EncoderFrame>(decode_wire(wire(e)).frame);
  EXPECT_EQ(de.seq, 65535);
  EXPECT_EQ(de.time_us, 0xFFFFFFFFu);
  EXPECT_EQ(de.right, INT32_MIN);
  EXPECT_EQ(de.left, INT32_MAX);
  EXPECT_EQ(de.status, 0xFF);
  const auto dc = std::get<CommandFrame>(decode_wire(wire(c)).frame);
  EXPECT_EQ(dc.right, INT16_MIN);
  const auto di = std::get<InfoFrame>(decode_wire(wire(i)).frame);
  EXPECT_EQ(di.firmware_version, 0xFFFF);
  EXPECT_EQ(di.boot_id, 0x00010000u);
  EXPECT_TRUE(std::signbit(di.torque_per_count));
}

TEST(Frames, EncodedFramesNeverExceedTheBufferAndHaveOneDelimiter) {
  for (const Frame& f : {Frame{CommandFrame{}}, Frame{EncoderFrame{}}, Frame{InfoFrame{}}}) {
    const Bytes w = wire(f);
    EXPECT_LE(w.size(), kMaxEncoded + 1);
    EXPECT_EQ(std::count(w.begin(), w.end(), 0), 1);
  }
}

// ---- rejects ---------------------------------------------------------------------------

TEST(FrameDecode, RejectsEverySingleBitFlip) {
  EncoderFrame e;
  e.seq = 3, e.time_us = 12345, e.right = 99, e.left = -7, e.boot_id = 42;
  // Flip each bit of the payload and CRC before COBS: the CRC catches every one.
  std::array<std::uint8_t, kEncoderPayload + 2> raw{};
  const Bytes w = wire(e);
  const auto n = cobs_decode({w.data(), w.size() - 1}, raw);
  ASSERT_TRUE(n);
  ASSERT_EQ(*n, kEncoderPayload + 2);
  for (std::size_t byte = 0; byte < *n; ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      auto bad = raw;
      bad[byte] ^= static_cast<std::uint8_t>(1 << bit);
      Bytes enc(bad.size() + 2);
      enc.resize(cobs_encode(bad, enc));
      const DecodedFrame d = decode(enc);
      EXPECT_FALSE(d.ok()) << "byte " << byte << " bit " << bit;
    }
  }
}

TEST(FrameDecode, RejectsABadCrc) {
  EXPECT_EQ(decode_wire(wire(CommandFrame{1, 1, 2, 3}, 0x0001)).error, FrameError::kBadCrc);
  EXPECT_EQ(decode_wire(wire(EncoderFrame{}, 0x8000)).error, FrameError::kBadCrc);
}

TEST(FrameDecode, RejectsShortLongAndGarbage) {
  EXPECT_EQ(decode(bytes({0x01})).error, FrameError::kTooShort);  // COBS of nothing
  EXPECT_EQ(decode(bytes({0x03, 0x01, 0x02})).error, FrameError::kTooShort);
  EXPECT_EQ(decode(bytes({0x05, 0x01, 0x02})).error, FrameError::kCobs);  // truncated block
  EXPECT_EQ(decode(Bytes(kMaxEncoded + 1, 0x11)).error, FrameError::kTooLong);
  std::mt19937 rng(3);
  int rejected = 0;
  for (int trial = 0; trial < 5000; ++trial) {
    Bytes g(std::uniform_int_distribution<std::size_t>(1, kMaxEncoded)(rng));
    for (auto& b : g)
      b = static_cast<std::uint8_t>(std::uniform_int_distribution<int>(1, 255)(rng));
    rejected += !decode(g).ok();
  }
  EXPECT_EQ(rejected, 5000);  // with a 1-in-65536 CRC pass chance, none of 5000 gets through
}

TEST(FrameDecode, RejectsUnknownTypesAndWrongLengths) {
  auto frame_of = [](Bytes payload) {
    const std::uint16_t crc = crc16(payload);
    payload.push_back(static_cast<std::uint8_t>(crc & 0xFF));
    payload.push_back(static_cast<std::uint8_t>(crc >> 8));
    return encoded(payload);
  };
  EXPECT_EQ(decode(frame_of(bytes({0x7F, 1, 2}))).error, FrameError::kUnknownType);
  EXPECT_EQ(decode(frame_of(bytes({0x01, 1, 2, 3}))).error,
            FrameError::kBadLength);                                            // short COMMAND
  EXPECT_EQ(decode(frame_of(bytes({0x02, 0}))).error, FrameError::kBadLength);  // INFO_REQUEST + 1
  EXPECT_EQ(decode(frame_of(Bytes(kEncoderPayload - 1, 0x81))).error, FrameError::kBadLength);
  EXPECT_TRUE(decode(frame_of(cat(bytes({0x81}), Bytes(kEncoderPayload - 1, 0)))).ok());
}

// ---- the splitter ----------------------------------------------------------------------

TEST(FrameSplitter, SplitsAStreamFedInAnyChunks) {
  Bytes stream;
  for (int i = 0; i < 50; ++i) {
    EncoderFrame e;
    e.seq = static_cast<std::uint16_t>(i);
    e.right = i * 1000, e.left = -i;
    stream = cat(stream, wire(e));
    if (i % 7 == 0) stream.push_back(0x00);  // extra delimiters are allowed
  }
  std::mt19937 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    FrameSplitter s;
    std::vector<int> seqs;
    int errors = 0;
    for (std::size_t at = 0; at < stream.size();) {
      const std::size_t n =
          std::min(stream.size() - at, std::uniform_int_distribution<std::size_t>(1, 40)(rng));
      s.feed({stream.data() + at, n}, [&](const DecodedFrame& d) {
        if (!d.ok()) return ++errors, void();
        seqs.push_back(std::get<EncoderFrame>(d.frame).seq);
      });
      at += n;
    }
    EXPECT_EQ(errors, 0);
    ASSERT_EQ(seqs.size(), 50u);
    for (int i = 0; i < 50; ++i) EXPECT_EQ(seqs[static_cast<std::size_t>(i)], i);
  }
}

TEST(FrameSplitter, ResynchronisesAfterGarbageAndOverlongInput) {
  FrameSplitter s;
  std::vector<FrameError> seen;
  auto feed = [&](const Bytes& b) {
    s.feed(b, [&](const DecodedFrame& d) { seen.push_back(d.error); });
  };
  feed(Bytes(3 * kMaxEncoded, 0x55));  // line noise longer than any frame, no delimiter
  feed(bytes({0x00}));
  feed(bytes({0x12, 0x34, 0x00}));  // a short piece of garbage
  feed(wire(CommandFrame{9, 1, 5, 6}));
  ASSERT_EQ(seen.size(), 3u);
  EXPECT_EQ(seen[0], FrameError::kTooLong);
  EXPECT_NE(seen[1], FrameError::kNone);
  EXPECT_EQ(seen[2], FrameError::kNone);
}

TEST(FrameSplitter, ResetDropsAPartialFrame) {
  FrameSplitter s;
  int good = 0, bad = 0;
  auto on = [&](const DecodedFrame& d) { d.ok() ? ++good : ++bad; };
  const Bytes w = wire(CommandFrame{1, 1, 1, 1});
  s.feed({w.data(), 4}, on);
  s.reset();
  s.feed(w, on);
  EXPECT_EQ(good, 1);
  EXPECT_EQ(bad, 0);
}

}  // namespace
}  // namespace testbed::robot::serial
