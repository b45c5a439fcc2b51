// Tests of protocol/messages.*: round trips of every message, body sizes, every rejection
// the decoder makes, and random datagrams (run under AddressSanitizer in the debug preset).
#include "protocol/messages.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <ostream>
#include <random>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace testbed::protocol {

// gtest prints a DecodeError as its name rather than a number (found by ADL, so not in the
// anonymous namespace).
void PrintTo(DecodeError e, std::ostream* os) { *os << to_string(e); }

namespace {

using Bytes = std::vector<std::uint8_t>;

// ---- Visitors over fields() ----

// Collects every field as printed text: doubles exactly (hex float), enums as numbers.
struct Printer {
  std::vector<std::string> out;
  template <class T>
    requires std::is_arithmetic_v<T> || std::is_enum_v<T>
  void operator()(const T& v) {
    if constexpr (std::is_floating_point_v<T>) {
      char buf[40];
      std::snprintf(buf, sizeof buf, "%a", v);
      out.emplace_back(buf);
    } else if constexpr (std::is_enum_v<T>) {
      out.push_back("enum " + std::to_string(static_cast<long long>(v)));
    } else if constexpr (std::is_signed_v<T>) {
      out.push_back(std::to_string(static_cast<long long>(v)));
    } else {
      out.push_back(std::to_string(static_cast<unsigned long long>(v)));
    }
  }
  template <std::size_t N>
  void operator()(const FixedString<N>& s) {
    std::string quoted = "\"";
    quoted.append(s.view()).push_back('"');
    out.push_back(std::move(quoted));
  }
  template <class T, std::size_t N>
  void operator()(const std::array<T, N>& a) {
    for (const T& v : a) (*this)(v);
  }
};

template <class M>
std::vector<std::string> printed(M m) {
  Printer p;
  m.fields(p);
  return p.out;
}

// Sets every field to a value distinct from its default and from every other field.
struct Filler {
  int k = 0;
  void operator()(MsgType& v) { ++k, v = MsgType::kPong; }
  void operator()(PlantKind& v) { ++k, v = PlantKind::kHardware; }
  void operator()(Mode& v) { ++k, v = Mode::kHolding; }
  void operator()(StopReason& v) { ++k, v = StopReason::kTimeout; }
  void operator()(WelcomeStatus& v) { ++k, v = WelcomeStatus::kNameInUse; }
  void operator()(AckStatus& v) { ++k, v = AckStatus::kRefused; }
  void operator()(double& v) { ++k, v = (k % 2 ? -1 : 1) * (k + 0.1 * std::sqrt(2.0)); }
  void operator()(std::uint8_t& v) { ++k, v = static_cast<std::uint8_t>(100 + k); }
  void operator()(std::uint16_t& v) { ++k, v = static_cast<std::uint16_t>(40000 + k); }
  void operator()(std::uint32_t& v) { ++k, v = 0x80000000u + static_cast<std::uint32_t>(k); }
  void operator()(std::int64_t& v) { ++k, v = -(std::int64_t{1} << 50) - k; }
  void operator()(std::uint64_t& v) { ++k, v = (std::uint64_t{1} << 63) + k; }
  template <std::size_t N>
  void operator()(FixedString<N>& s) {
    ++k;
    ASSERT_TRUE(s.assign("field-" + std::to_string(k)));
  }
  template <class T, std::size_t N>
  void operator()(std::array<T, N>& a) {
    for (T& v : a) (*this)(v);
  }
};

template <class M>
M filled() {
  M m;
  Filler f;
  m.fields(f);
  return m;
}

// Counts the doubles of a message, or sets the index-th one to `value`.
struct DoublePoker {
  std::size_t index = std::numeric_limits<std::size_t>::max();
  double value = 0;
  std::size_t count = 0;
  void operator()(double& v) {
    if (count++ == index) v = value;
  }
  template <class T>
  void operator()(T&) {}
  template <class T, std::size_t N>
  void operator()(std::array<T, N>& a) {
    for (T& v : a) (*this)(v);
  }
};

template <class M>
std::size_t double_count() {
  M m;
  DoublePoker p;
  m.fields(p);
  return p.count;
}

// ---- Datagram helpers ----

Header sample_header() {
  Header h;
  h.sender = 0xA1B2C3D4;
  h.seq = 0x0BADF00D;
  h.send_time_ns = 0x0123456789ABCDEF;
  h.flags = 0xBEEF;
  return h;
}

// Exactly sized, so AddressSanitizer sees any read past the datagram.
Bytes encoded(const Message& m, const Header& h = sample_header()) {
  std::array<std::uint8_t, kMaxDatagram> buf{};
  const std::size_t n = encode(h, m, buf);
  EXPECT_GT(n, 0u);
  return Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
}

void set_body_length(Bytes& d, std::size_t n) {
  d[4] = static_cast<std::uint8_t>(n & 0xFF);
  d[5] = static_cast<std::uint8_t>(n >> 8);
}
void patch_body_length(Bytes& d) { set_body_length(d, d.size() - kHeaderSize); }

DecodeError decode_error(const Bytes& d) { return decode(d).error; }

// ---- Every message type ----

using AllMessages = ::testing::Types<Hello, Welcome, Assign, Start, Stop, Estop, Ack, Reference,
                                     LeaderState, State, Ping, Pong, EstopReport>;
struct TypeName {
  template <class M>
  static std::string GetName(int) {
    return to_string(M::kType);
  }
};

template <class M>
class EveryMessage : public ::testing::Test {};
TYPED_TEST_SUITE(EveryMessage, AllMessages, TypeName);

TYPED_TEST(EveryMessage, FixtureSetsEveryFieldToADistinctNonDefaultValue) {
  const std::vector<std::string> values = printed(filled<TypeParam>());
  const std::vector<std::string> defaults = printed(TypeParam{});
  ASSERT_EQ(values.size(), defaults.size());
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_NE(values[i], defaults[i]) << "field " << i;
  EXPECT_EQ(std::set<std::string>(values.begin(), values.end()).size(), values.size());
}

TYPED_TEST(EveryMessage, RoundTripsEveryField) {
  const TypeParam m = filled<TypeParam>();
  Header in = sample_header();
  in.magic = 0;                  // encode sets magic, version, type and body_length
  in.version = 9;
  in.type = TypeParam::kType == MsgType::kHello ? MsgType::kPong : MsgType::kHello;
  in.body_length = 999;
  const Bytes d = encoded(m, in);
  ASSERT_EQ(d.size(), kHeaderSize + body_size(m));

  const Decoded out = decode(d);
  ASSERT_EQ(out.error, DecodeError::kNone);
  EXPECT_EQ(out.header.magic, kMagic);
  EXPECT_EQ(out.header.version, kVersion);
  EXPECT_EQ(out.header.type, TypeParam::kType);
  EXPECT_EQ(out.header.body_length, body_size(m));
  EXPECT_EQ(out.header.flags, in.flags);
  EXPECT_EQ(out.header.sender, in.sender);
  EXPECT_EQ(out.header.seq, in.seq);
  EXPECT_EQ(out.header.send_time_ns, in.send_time_ns);
  ASSERT_TRUE(std::holds_alternative<TypeParam>(out.message));
  EXPECT_EQ(printed(std::get<TypeParam>(out.message)), printed(m));
}

TYPED_TEST(EveryMessage, EncodeReturnsZeroWhenTheOutputIsTooSmall) {
  const TypeParam m = filled<TypeParam>();
  const std::size_t n = kHeaderSize + body_size(m);
  std::vector<std::uint8_t> buf(n + 8, 0xA5);
  for (const std::size_t size : {std::size_t{0}, kHeaderSize - 1, kHeaderSize, n - 1}) {
    EXPECT_EQ(encode(sample_header(), m, std::span(buf).first(size)), 0u) << size;
    for (std::size_t i = size; i < buf.size(); ++i) ASSERT_EQ(buf[i], 0xA5) << size << " " << i;
  }
  EXPECT_EQ(encode(sample_header(), m, std::span(buf).first(n)), n);
  EXPECT_EQ(buf[n], 0xA5);
}

TYPED_TEST(EveryMessage, RejectsEveryTruncation) {
  const Bytes full = encoded(filled<TypeParam>());
  ASSERT_TRUE(decode(full).ok());
  for (std::size_t len = kHeaderSize; len < full.size(); ++len) {
    Bytes d(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(len));
    EXPECT_EQ(decode_error(d), DecodeError::kLengthMismatch) << len;
    patch_body_length(d);
    EXPECT_EQ(decode_error(d), DecodeError::kBadBody) << len;
  }
}

TYPED_TEST(EveryMessage, RejectsATrailingByte) {
  Bytes d = encoded(filled<TypeParam>());
  d.push_back(0);
  EXPECT_EQ(decode_error(d), DecodeError::kLengthMismatch);
  patch_body_length(d);
  EXPECT_EQ(decode_error(d), DecodeError::kBadBody);
}

TYPED_TEST(EveryMessage, RejectsNonFiniteDoubles) {
  const std::size_t n = double_count<TypeParam>();
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(),
                        -std::numeric_limits<double>::quiet_NaN(),
                        std::bit_cast<double>(std::uint64_t{0x7FF0000000000001}),  // signalling
                        std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity()};
  for (std::size_t i = 0; i < n; ++i) {
    for (const double v : bad) {
      TypeParam m = filled<TypeParam>();
      DoublePoker poke{i, v};
      m.fields(poke);
      const Bytes d = encoded(m);  // the encoder does not check; the decoder does
      EXPECT_EQ(decode_error(d), DecodeError::kBadField) << "double " << i << " = " << v;
    }
  }
}

TYPED_TEST(EveryMessage, AcceptsExtremeFiniteDoublesBitExactly) {
  const std::size_t n = double_count<TypeParam>();
  const double edge[] = {std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(),
                         std::numeric_limits<double>::denorm_min(), -0.0};
  for (std::size_t i = 0; i < n; ++i) {
    for (const double v : edge) {
      TypeParam m = filled<TypeParam>();
      DoublePoker poke{i, v};
      m.fields(poke);
      const Bytes d = encoded(m);
      const Decoded out = decode(d);
      ASSERT_TRUE(out.ok()) << "double " << i << " = " << v;
      EXPECT_EQ(printed(std::get<TypeParam>(out.message)), printed(m));
      EXPECT_EQ(encoded(out.message), d);
    }
  }
}

// ---- Sizes ----

TEST(BodySize, EmptyNames) {
  EXPECT_EQ(body_size(Hello{}), 110u);
  EXPECT_EQ(body_size(Welcome{}), 5u);
  EXPECT_EQ(body_size(Assign{}), 219u);
  EXPECT_EQ(body_size(Start{}), 20u);
  EXPECT_EQ(body_size(Stop{}), 4u);
  EXPECT_EQ(body_size(Estop{}), 1u);
  EXPECT_EQ(body_size(Ack{}), 6u);
  EXPECT_EQ(body_size(Reference{}), 124u);
  EXPECT_EQ(body_size(LeaderState{}), 76u);
  EXPECT_EQ(body_size(State{}), 195u);
  EXPECT_EQ(body_size(Ping{}), 4u);
  EXPECT_EQ(body_size(Pong{}), 20u);
  EXPECT_EQ(body_size(EstopReport{}), 13u);
}

TEST(BodySize, LongestNamesAndTheyRoundTrip) {
  const std::string longest(kNameMax, 'n');
  Hello h;
  ASSERT_TRUE(h.name.assign(longest));
  EXPECT_EQ(body_size(h), 110u + kNameMax);
  Assign a;
  ASSERT_TRUE(a.agent.assign(longest));
  ASSERT_TRUE(a.leader_name.assign(std::string(kNameMax, 'L')));
  EXPECT_EQ(body_size(a), 219u + 2 * kNameMax);
  EXPECT_LE(kHeaderSize + body_size(a), kMaxDatagram);

  const Decoded dh = decode(encoded(h));
  ASSERT_TRUE(dh.ok());
  EXPECT_EQ(std::get<Hello>(dh.message).name.view(), longest);
  const Decoded da = decode(encoded(a));
  ASSERT_TRUE(da.ok());
  EXPECT_EQ(printed(std::get<Assign>(da.message)), printed(a));
}

TEST(Encode, HeaderIsLittleEndianWithTheMagicSpellingFT) {
  Header h;
  h.sender = 3;
  h.seq = 42;
  h.send_time_ns = 1234567890123;
  const Bytes d = encoded(Ping{7}, h);
  const Bytes expected = {'F',  'T',  0x02, 0x0B, 0x04, 0x00, 0x00, 0x00, 0x03, 0x00,
                          0x00, 0x00, 0x2A, 0x00, 0x00, 0x00, 0xCB, 0x04, 0xFB, 0x71,
                          0x1F, 0x01, 0x00, 0x00, 0x07, 0x00, 0x00, 0x00};
  EXPECT_EQ(d, expected);  // the example in docs/protocol.md
}

// ---- Header rejections, in the decoder's order ----

TEST(Decode, RejectsShorterThanAHeader) {
  const Bytes valid = encoded(filled<State>());
  for (std::size_t len = 0; len < kHeaderSize; ++len) {
    EXPECT_EQ(decode_error(Bytes(valid.begin(), valid.begin() + static_cast<std::ptrdiff_t>(len))),
              DecodeError::kTooShort)
        << len;
    EXPECT_EQ(decode_error(Bytes(len, 0)), DecodeError::kTooShort) << len;
  }
}

TEST(Decode, RejectsLongerThanTheMaximum) {
  for (const std::size_t len : {kMaxDatagram + 1, std::size_t{1300}, std::size_t{9000},
                                kHeaderSize + 65535}) {
    Bytes d = encoded(Ping{1});
    d.resize(len, 0);
    set_body_length(d, std::min<std::size_t>(len - kHeaderSize, 65535));
    EXPECT_EQ(decode_error(d), DecodeError::kTooLong) << len;
  }
  Bytes d = encoded(Ping{1});  // the maximum itself passes the header checks
  d.resize(kMaxDatagram, 0);
  patch_body_length(d);
  EXPECT_EQ(decode_error(d), DecodeError::kBadBody);
}

TEST(Decode, RejectsWrongMagic) {
  for (const std::uint16_t magic : {0x0000, 0x4654, 0x5447, 0x5546, 0xFFFF}) {
    Bytes d = encoded(Ping{1});
    d[0] = static_cast<std::uint8_t>(magic & 0xFF);
    d[1] = static_cast<std::uint8_t>(magic >> 8);
    EXPECT_EQ(decode_error(d), DecodeError::kBadMagic) << magic;
  }
}

TEST(Decode, RejectsWrongVersion) {
  for (const std::uint8_t version : {0, 1, 3, 255}) {  // 1: before HELLO had a secret
    Bytes d = encoded(Ping{1});
    d[2] = version;
    EXPECT_EQ(decode_error(d), DecodeError::kBadVersion) << int{version};
  }
}

TEST(Decode, RejectsUnknownType) {
  for (const std::uint8_t type : {0, 14, 15, 255}) {
    Bytes d = encoded(Ping{1});
    d[3] = type;
    const Decoded out = decode(d);
    EXPECT_EQ(out.error, DecodeError::kUnknownType) << int{type};
    EXPECT_EQ(out.header.seq, sample_header().seq);
  }
}

TEST(Decode, ChecksInOrder) {
  // Each datagram fails two checks; the earlier one is reported.
  Bytes tiny(kHeaderSize - 1, 0);  // too short, bad magic
  EXPECT_EQ(decode_error(tiny), DecodeError::kTooShort);
  Bytes huge(kMaxDatagram + 1, 0);  // too long, bad magic
  EXPECT_EQ(decode_error(huge), DecodeError::kTooLong);
  Bytes d = encoded(Ping{1});
  d[0] = 0, d[2] = 9;  // bad magic, bad version
  EXPECT_EQ(decode_error(d), DecodeError::kBadMagic);
  d = encoded(Ping{1});
  d[2] = 9, d[4] = 9;  // bad version, length mismatch
  EXPECT_EQ(decode_error(d), DecodeError::kBadVersion);
  d = encoded(Ping{1});
  d[3] = 200, d[4] = 9;  // length mismatch, unknown type
  EXPECT_EQ(decode_error(d), DecodeError::kLengthMismatch);
  d = encoded(Ping{1});
  d[3] = 200, d.push_back(0), patch_body_length(d);  // unknown type, bad body for a PING
  EXPECT_EQ(decode_error(d), DecodeError::kUnknownType);
  d = encoded(Hello{});
  d[kHeaderSize + 1] = 7, d.pop_back(), patch_body_length(d);  // bad field, short body
  EXPECT_EQ(decode_error(d), DecodeError::kBadBody);
}

TEST(Decode, IgnoresFlagsAndSender) {
  Header h;
  h.flags = 0xFFFF;
  h.sender = 0xFFFFFFFF;
  const Decoded out = decode(encoded(Estop{}, h));
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(out.header.flags, 0xFFFF);
}

// ---- Body rejections ----

// An enum byte at `offset` in the body of `msg` (names empty), its valid range and what
// a valid value decodes to (which checks the offsets docs/protocol.md gives).
struct EnumCase {
  const char* what;
  Message msg;
  std::size_t offset;
  int lo, hi;
  int (*read)(const Message&);
};

TEST(Decode, RejectsOutOfRangeEnums) {
  const EnumCase cases[] = {
      {"Hello.plant", Hello{}, 1, 0, 1,
       [](const Message& m) { return int(std::get<Hello>(m).plant); }},
      {"Welcome.status", Welcome{}, 4, 0, 2,
       [](const Message& m) { return int(std::get<Welcome>(m).status); }},
      {"Ack.acked_type", Ack{}, 0, 1, 13,
       [](const Message& m) { return int(std::get<Ack>(m).acked_type); }},
      {"Ack.status", Ack{}, 5, 0, 5,
       [](const Message& m) { return int(std::get<Ack>(m).status); }},
      {"State.mode", State{}, 12, 0, 7,
       [](const Message& m) { return int(std::get<State>(m).mode); }},
      {"State.stop_reason", State{}, 13, 0, 3,
       [](const Message& m) { return int(std::get<State>(m).stop_reason); }},
  };
  for (const EnumCase& c : cases) {
    for (int raw = 0; raw < 256; ++raw) {
      Bytes d = encoded(c.msg);
      d[kHeaderSize + c.offset] = static_cast<std::uint8_t>(raw);
      const Decoded out = decode(d);
      if (raw >= c.lo && raw <= c.hi) {
        ASSERT_TRUE(out.ok()) << c.what << " = " << raw;
        EXPECT_EQ(c.read(out.message), raw) << c.what;
      } else {
        EXPECT_EQ(out.error, DecodeError::kBadField) << c.what << " = " << raw;
      }
    }
  }
}

TEST(Decode, AcceptsAnyValueInPlainByteFields) {
  // ly_comp and the 0/1 flags are plain bytes: range checks are the receiver's.
  Assign a;
  a.leader_is_robot = 7;
  a.ly_comp = 200;
  a.has_sim = 2;
  const Decoded out = decode(encoded(a));
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(std::get<Assign>(out.message).ly_comp, 200);
}

TEST(Decode, NameLengthAboveTheMaximumIsABadBody) {
  // The layout cannot be followed past such a length byte, so it is kBadBody, not kBadField.
  for (const std::uint8_t n : {33, 34, 200, 255}) {
    Bytes hello = encoded(Hello{});
    hello[kHeaderSize] = n;
    EXPECT_EQ(decode_error(hello), DecodeError::kBadBody) << int{n};
    Bytes assign = encoded(Assign{});
    assign[kHeaderSize + 10] = n;  // leader_name after an empty agent name
    EXPECT_EQ(decode_error(assign), DecodeError::kBadBody) << int{n};
  }
}

TEST(Decode, NameRunningPastTheDatagramIsABadBody) {
  for (const std::uint8_t n : {1, 20, 32}) {
    Bytes d = encoded(Hello{});
    d.resize(kHeaderSize + 1);  // only the length byte is left
    d[kHeaderSize] = n;
    patch_body_length(d);
    EXPECT_EQ(decode_error(d), DecodeError::kBadBody) << int{n};
  }
}

TEST(Decode, NameLengthThatShiftsTheLayoutIsABadBody) {
  Bytes d = encoded(Hello{});  // empty name: claiming 3 bytes leaves 3 too few for the rest
  d[kHeaderSize] = 3;
  EXPECT_EQ(decode_error(d), DecodeError::kBadBody);
}

// ---- Random datagrams ----

// Every decode either fails with a known error or yields a message that re-encodes to the
// same bytes. Returns whether it decoded.
bool check_decode(const Bytes& d) {
  const Decoded out = decode(d);
  EXPECT_STRNE(to_string(out.error), "?");
  if (!out.ok()) return false;
  std::array<std::uint8_t, kMaxDatagram> buf{};
  const std::size_t n = encode(out.header, out.message, buf);
  EXPECT_EQ(Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n)), d);
  return true;
}

// Every message type with default fields (names empty), in type order, then with filled()
// fields.
template <class... M>
std::vector<Bytes> valid_datagrams() {
  std::vector<Bytes> out;
  (out.push_back(encoded(M{})), ...);
  (out.push_back(encoded(filled<M>())), ...);
  return out;
}

std::vector<Bytes> all_valid_datagrams() {
  return valid_datagrams<Hello, Welcome, Assign, Start, Stop, Estop, Ack, Reference, LeaderState,
                         State, Ping, Pong, EstopReport>();
}

TEST(Random, RandomBytesNeverCrashAndDecodedOnesReencode) {
  const std::vector<Bytes> valid = all_valid_datagrams();
  std::mt19937_64 rng(20240611);
  std::uniform_int_distribution<std::size_t> length(0, 1300);
  std::uniform_int_distribution<int> type(0, 13), coin(0, 3);
  int decoded = 0;
  for (int i = 0; i < 200000; ++i) {
    const int t = type(rng);
    const int shape = coin(rng);
    // A quarter are as long as the body of type t with empty names.
    Bytes d(shape == 0 && t >= 1 && t <= 12 ? valid[t - 1].size() : length(rng));
    for (std::size_t j = 0; j < d.size(); j += 8) {
      const std::uint64_t word = rng();
      std::memcpy(d.data() + j, &word, std::min<std::size_t>(8, d.size() - j));
    }
    // Half get a plausible header so that the body decoders see random bodies too.
    if (d.size() >= kHeaderSize && shape <= 1) {
      d[0] = 'F', d[1] = 'T', d[2] = kVersion, d[3] = static_cast<std::uint8_t>(t);
      patch_body_length(d);
    }
    decoded += check_decode(d);
    if (HasFailure()) return;
  }
  EXPECT_GT(decoded, 10000);  // most bodies of the right size and without names decode
}

TEST(Random, MutatedDatagramsNeverCrashAndDecodedOnesReencode) {
  const std::vector<Bytes> seeds = all_valid_datagrams();
  std::mt19937_64 rng(42);
  std::uniform_int_distribution<std::size_t> pick(0, seeds.size() - 1);
  std::uniform_int_distribution<int> flips(1, 8), mask(1, 255), resize(-8, 8), coin(0, 3);
  int decoded = 0;
  for (int i = 0; i < 200000; ++i) {
    Bytes d = seeds[pick(rng)];
    const int n = flips(rng);
    for (int f = 0; f < n; ++f) {
      d[std::uniform_int_distribution<std::size_t>(0, d.size() - 1)(rng)] ^=
          static_cast<std::uint8_t>(mask(rng));
    }
    if (coin(rng) == 0) {  // a quarter also change length, with the header kept consistent
      d.resize(static_cast<std::size_t>(static_cast<int>(d.size()) + resize(rng)));
      patch_body_length(d);
    }
    decoded += check_decode(d);
    if (HasFailure()) return;
  }
  EXPECT_GT(decoded, 1000);
}

}  // namespace
}  // namespace testbed::protocol
