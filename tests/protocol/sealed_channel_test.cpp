// Tests protocol/sealed_channel.*: the one piece between a socket and the protocol on every
// side (server, daemon, testbed-estop). Sealing gives the bytes of docs/protocol.md's
// example, numbered 1, 2, ...; opening verifies, counts by result and says a key mismatch
// once. Every clock is a number passed in.
#include "protocol/sealed_channel.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "protocol/auth.h"
#include "protocol/messages.h"
#include "tests/protocol/documented_ping.h"

namespace testbed::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;

constexpr std::int64_t kWall = 1'700'000'000'000'000'000;  // 2023-11-14T22:13:20Z [ns]
constexpr std::int64_t kMono = 1'234'567'890'123;          // the example's send_time_ns

AuthKey key_of(const std::string& s) { return AuthKey{Bytes(s.begin(), s.end())}; }
const AuthKey kKey = key_of("testbed-lab-key-0123456789abcdef");  // 32 bytes, as auth_test

Bytes seal(SealedChannel& c, const Message& m, std::uint32_t sender = 3,
           std::int64_t wall = kWall) {
  std::array<std::uint8_t, kMaxDatagram> buf{};
  const auto s = c.seal(sender, m, buf, kMono, wall);
  return {s.bytes.begin(), s.bytes.end()};
}

// What encode() alone writes for `m` (the unsigned datagram).
Bytes encoded(const Message& m, std::uint32_t seq, std::uint32_t sender = 3) {
  std::array<std::uint8_t, kMaxDatagram> buf{};
  Header h;
  h.sender = sender;
  h.seq = seq;
  h.send_time_ns = kMono;
  const std::size_t n = encode(h, m, buf);
  return {buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n)};
}

TEST(SealedChannel, TheDocumentationsPingIsTheseBytesAtSeq42) {
  SealedChannel c(kKey);
  for (int i = 1; i < 42; ++i) seal(c, Ping{7});
  // tests/protocol/auth_test.cpp, ThePingOfTheDocumentationSignedIsTheseBytes.
  const Bytes& expected = kDocumentedSignedPing;
  EXPECT_EQ(seal(c, Ping{7}), expected);
}

// The server's core numbers its own datagrams: sealed with the seq given, the channel's
// own numbering untouched.
TEST(SealedChannel, SealNumberedWritesTheGivenSeqAndLeavesTheChannelsOwn) {
  SealedChannel c(std::nullopt);
  std::array<std::uint8_t, kMaxDatagram> buf{};
  const auto s = c.seal_numbered(3, 42, Ping{7}, buf, kMono, kWall);
  EXPECT_EQ(s.seq, 42u);
  EXPECT_EQ(Bytes(s.bytes.begin(), s.bytes.end()), encoded(Ping{7}, 42));
  EXPECT_EQ(seal(c, Ping{7}), encoded(Ping{7}, 1));
}

TEST(SealedChannel, WithoutAKeyTheBytesAreEncodesAlone) {
  SealedChannel c(std::nullopt);
  EXPECT_FALSE(c.has_key());
  EXPECT_EQ(seal(c, Ping{7}), encoded(Ping{7}, 1));
  EXPECT_EQ(seal(c, Estop{}, kOperatorId), encoded(Estop{}, 2, kOperatorId));
}

TEST(SealedChannel, NumbersFromOneAndTakesANumberEvenWhenItDoesNotFit) {
  SealedChannel c(kKey);
  std::array<std::uint8_t, kMaxDatagram> buf{};
  std::array<std::uint8_t, 30> small{};  // a header and a PING, not the trailer
  EXPECT_EQ(c.seal(0, Ping{1}, buf, kMono, kWall).seq, 1u);
  const auto refused = c.seal(0, Ping{2}, small, kMono, kWall);
  EXPECT_TRUE(refused.bytes.empty());
  EXPECT_EQ(refused.seq, 2u);
  const auto third = c.seal(0, Ping{3}, buf, kMono, kWall);
  EXPECT_EQ(third.seq, 3u);
  EXPECT_EQ(third.bytes.data(), buf.data());  // in the caller's buffer
}

TEST(SealedChannel, OpenGivesTheDatagramThatDecodesAndARepeatIsAReplay) {
  SealedChannel tx(kKey), rx(kKey);
  const Bytes d = seal(tx, Ping{9});
  const SealedChannel::Opened o = rx.open(d, kWall + 1'000'000);
  ASSERT_TRUE(o.ok());
  EXPECT_FALSE(o.first_mismatch);
  EXPECT_EQ(Bytes(o.payload.begin(), o.payload.end()), Bytes(d.begin(), d.end() - kTrailerSize));
  const Decoded m = decode(o.payload);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(std::get<Ping>(m.message).ping_id, 9u);
  EXPECT_EQ(m.header.seq, 1u);
  const SealedChannel::Opened again = rx.open(d, kWall + 2'000'000);
  EXPECT_EQ(again.result, AuthResult::kReplayed);
  EXPECT_TRUE(again.payload.empty());
  EXPECT_EQ(rx.counts()[AuthResult::kOk], 1u);
  EXPECT_EQ(rx.counts()[AuthResult::kReplayed], 1u);
}

TEST(SealedChannel, StaleAndAnotherKeyAreDroppedWithoutAMismatchToSay) {
  SealedChannel tx(kKey), other(key_of("another-lab-key-0123456789abcdef")),
      rx(kKey, ReplayConfig{.window_ns = 1'000'000'000});
  const SealedChannel::Opened stale = rx.open(seal(tx, Ping{1}), kWall + 1'000'000'001);
  EXPECT_EQ(stale.result, AuthResult::kStale);
  EXPECT_FALSE(stale.first_mismatch);
  const SealedChannel::Opened forged = rx.open(seal(other, Ping{1}), kWall);
  EXPECT_EQ(forged.result, AuthResult::kBadTag);
  EXPECT_FALSE(forged.first_mismatch);
}

TEST(SealedChannel, AKeyMismatchIsToldOnceOfEachKindAndCountedEveryTime) {
  SealedChannel keyed(kKey), bare(std::nullopt);
  // A keyed side receiving unsigned datagrams.
  EXPECT_TRUE(keyed.open(seal(bare, Ping{1}), kWall).first_mismatch);
  const SealedChannel::Opened second = keyed.open(seal(bare, Ping{2}), kWall);
  EXPECT_EQ(second.result, AuthResult::kUnsigned);
  EXPECT_FALSE(second.first_mismatch);
  EXPECT_EQ(keyed.counts()[AuthResult::kUnsigned], 2u);
  // A side without a key receiving signed ones; unsigned ones pass whole.
  SealedChannel tx(kKey);
  const SealedChannel::Opened no_key = bare.open(seal(tx, Ping{3}), kWall);
  EXPECT_EQ(no_key.result, AuthResult::kNoKey);
  EXPECT_TRUE(no_key.first_mismatch);
  EXPECT_FALSE(bare.open(seal(tx, Ping{4}), kWall).first_mismatch);
  const Bytes plain = encoded(Ping{5}, 7);
  const SealedChannel::Opened passed = bare.open(plain, kWall);
  ASSERT_TRUE(passed.ok());
  EXPECT_EQ(Bytes(passed.payload.begin(), passed.payload.end()), plain);
  EXPECT_EQ(bare.counts()[AuthResult::kNoKey], 2u);
  EXPECT_EQ(bare.counts()[AuthResult::kOk], 1u);
}

}  // namespace
}  // namespace testbed::protocol
