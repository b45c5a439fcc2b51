// Tests of protocol/wire.h: FixedString, and the bounds-checked little-endian Writer and Reader.
#include "protocol/wire.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace testbed::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;
constexpr std::uint8_t kCanary = 0xA5;

TEST(FixedString, AssignAcceptsUpToCapacity) {
  FixedString<32> s;
  EXPECT_TRUE(s.assign(""));
  EXPECT_EQ(s.size, 0);
  const std::string full(32, 'x');
  EXPECT_TRUE(s.assign(full));
  EXPECT_EQ(s.size, 32);
  EXPECT_EQ(s.str(), full);
}

TEST(FixedString, AssignRefusesLongerThanCapacityAndKeepsTheOldValue) {
  FixedString<32> s("robot-1");
  EXPECT_FALSE(s.assign(std::string(33, 'x')));
  EXPECT_FALSE(s.assign(std::string(255, 'y')));
  EXPECT_EQ(s.view(), "robot-1");
  const FixedString<32> implicit = std::string_view(std::string(40, 'z'));
  EXPECT_EQ(implicit.size, 0);
}

TEST(FixedString, EqualityComparesOnlyTheUsedBytes) {
  FixedString<8> a("abc");
  FixedString<8> b("abcdefg");
  ASSERT_TRUE(b.assign("abc"));  // b keeps "defg" in its unused bytes
  EXPECT_EQ(a, b);
  EXPECT_FALSE(a == FixedString<8>("abd"));
  EXPECT_FALSE(a == FixedString<8>("ab"));
}

TEST(Writer, WritesLittleEndian) {
  Bytes buf(2 + 4 + 8 + 8 + 1);
  Writer w(buf);
  w(std::uint16_t{0x1234});
  w(std::uint32_t{0xA1B2C3D4});
  w(std::int64_t{-2});
  w(1.0);
  enum class E : std::uint8_t { kSeven = 7 };
  w(E::kSeven);
  ASSERT_TRUE(w.ok());
  EXPECT_EQ(w.size(), buf.size());
  const Bytes expected = {0x34, 0x12, 0xD4, 0xC3, 0xB2, 0xA1, 0xFE, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF,
                          0xFF, 0xFF, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xF0, 0x3F, 0x07};
  EXPECT_EQ(buf, expected);
}

TEST(Writer, FixedStringIsALengthByteAndItsBytes) {
  Bytes buf(8, kCanary);
  Writer w(buf);
  w(FixedString<32>("abc"));
  w(FixedString<32>(""));
  ASSERT_TRUE(w.ok());
  EXPECT_EQ(w.size(), 5u);
  EXPECT_EQ(buf, (Bytes{3, 'a', 'b', 'c', 0, kCanary, kCanary, kCanary}));
}

TEST(Writer, RefusesToOverflowAndStaysFailed) {
  Bytes backing(16, kCanary);
  Writer w{std::span(backing).first(5)};
  w(std::uint32_t{0x01020304});
  ASSERT_TRUE(w.ok());
  EXPECT_EQ(w.size(), 4u);
  w(std::uint16_t{0xFFFF});  // 2 bytes, 1 left
  EXPECT_FALSE(w.ok());
  EXPECT_EQ(w.size(), 4u);
  w(std::uint8_t{0xEE});  // would fit, but the writer has failed
  EXPECT_FALSE(w.ok());
  EXPECT_EQ(w.size(), 4u);
  EXPECT_EQ(backing[4], kCanary);
  for (std::size_t i = 5; i < backing.size(); ++i) EXPECT_EQ(backing[i], kCanary) << i;
}

TEST(Writer, RefusesAStringThatDoesNotFit) {
  Bytes backing(8, kCanary);
  Writer w{std::span(backing).first(4)};
  w(FixedString<32>("abcd"));  // needs 5 bytes
  EXPECT_FALSE(w.ok());
  // The length byte fits and is written; nothing after the buffer is touched.
  for (std::size_t i = 4; i < backing.size(); ++i) EXPECT_EQ(backing[i], kCanary) << i;
}

TEST(Writer, EmptyBuffer) {
  Writer w(std::span<std::uint8_t>{});
  w(std::uint8_t{1});
  EXPECT_FALSE(w.ok());
  EXPECT_EQ(w.size(), 0u);
}

TEST(Reader, ReadsLittleEndian) {
  const Bytes buf = {0x34, 0x12, 0xD4, 0xC3, 0xB2, 0xA1, 0x00, 0x00,
                     0x00, 0x00, 0x00, 0x00, 0xF0, 0xBF, 0x02};
  Reader r(buf);
  std::uint16_t a = 0;
  std::uint32_t b = 0;
  double c = 0;
  enum class E : std::uint8_t { kTwo = 2 };
  E e{};
  r(a), r(b), r(c), r(e);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(a, 0x1234);
  EXPECT_EQ(b, 0xA1B2C3D4u);
  EXPECT_EQ(c, -1.0);
  EXPECT_EQ(e, E::kTwo);
  EXPECT_EQ(r.remaining(), 0u);
}

TEST(Reader, ShortReadFailsZeroesTheValueAndStaysFailed) {
  const Bytes buf = {1, 2, 3};
  Reader r(buf);
  std::uint16_t a = 0;
  r(a);
  EXPECT_EQ(a, 0x0201);
  std::uint32_t b = 0xDEADBEEF;
  r(b);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(b, 0u);
  EXPECT_EQ(r.remaining(), 1u);
  std::uint8_t c = 0xEE;
  r(c);  // would fit, but the reader has failed
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(c, 0);
  EXPECT_EQ(r.remaining(), 1u);
}

TEST(Reader, FixedStringRoundTrip) {
  Bytes buf(1 + 7 + 1 + 32);
  Writer w(buf);
  w(FixedString<32>("agent-7"));
  w(FixedString<32>(std::string(32, 'q')));
  ASSERT_TRUE(w.ok());
  Reader r{std::span(buf).first(w.size())};
  FixedString<32> a, b;
  r(a), r(b);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(a.view(), "agent-7");
  EXPECT_EQ(b.view(), std::string(32, 'q'));
  EXPECT_EQ(r.remaining(), 0u);
}

TEST(Reader, FixedStringLengthAboveCapacityFailsWithoutReadingOn) {
  for (const std::uint8_t n : {33, 34, 128, 255}) {
    // Exactly sized heap buffer: AddressSanitizer catches any read past it.
    Bytes buf(1 + 33, 'x');
    buf[0] = n;
    Reader r(buf);
    FixedString<32> s("old");
    r(s);
    EXPECT_FALSE(r.ok()) << int{n};
    EXPECT_EQ(r.remaining(), 33u) << int{n};
  }
}

TEST(Reader, TruncatedFixedStringFailsAndIsEmpty) {
  Bytes buf = {10, 'a', 'b', 'c'};
  Reader r(buf);
  FixedString<32> s("old");
  r(s);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(s.size, 0);
}

TEST(Reader, Arrays) {
  Bytes buf(3 * 8);
  Writer w(buf);
  w(std::array<double, 3>{1.5, -2.25, 1e300});
  ASSERT_TRUE(w.ok());
  Reader r(buf);
  std::array<double, 3> a{};
  r(a);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(a, (std::array<double, 3>{1.5, -2.25, 1e300}));
  Reader short_reader{std::span(buf).first(20)};
  short_reader(a);
  EXPECT_FALSE(short_reader.ok());
  EXPECT_EQ(a[2], 0.0);
}

}  // namespace
}  // namespace testbed::protocol
