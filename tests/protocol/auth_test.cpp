// Tests protocol/auth.*: the signed trailer byte by byte (the example of docs/protocol.md,
// "Authentication"), verification (every bit flip, another key, truncation, unsigned),
// the replay window (wall time and the cache of datagrams taken) and the key file's
// refusals. Every clock is a number passed in.
#include "protocol/auth.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "protocol/messages.h"
#include "tests/protocol/documented_ping.h"

namespace testbed::protocol {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

constexpr std::int64_t kWall = 1'700'000'000'000'000'000;  // 2023-11-14T22:13:20Z [ns]

AuthKey key_of(const std::string& s) { return AuthKey{Bytes(s.begin(), s.end())}; }
const AuthKey kKey = key_of("testbed-lab-key-0123456789abcdef");  // 32 bytes

// The PING of docs/protocol.md's example: robot 3, seq 42, send_time_ns 1 234 567 890 123.
Bytes ping(std::uint32_t seq = 42, std::int64_t send_time_ns = 1'234'567'890'123,
           std::uint32_t sender = 3) {
  std::array<std::uint8_t, kMaxDatagram> buf{};
  Header h;
  h.sender = sender;
  h.seq = seq;
  h.send_time_ns = send_time_ns;
  const std::size_t n = encode(h, Ping{7}, buf);
  return Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
}

Bytes signed_copy(const Bytes& d, std::int64_t wall = kWall, const AuthKey& key = kKey) {
  Bytes out(kMaxDatagram);
  std::copy(d.begin(), d.end(), out.begin());
  const std::size_t n = DatagramSigner(key).sign(out, d.size(), wall);
  out.resize(n);
  return out;
}

TEST(AuthSign, ThePingOfTheDocumentationSignedIsTheseBytes) {
  const Bytes d = signed_copy(ping());
  const Bytes& expected = kDocumentedSignedPing;
  EXPECT_EQ(d, expected);
  EXPECT_EQ(d.size(), 28 + kTrailerSize);
}

TEST(AuthSign, SetsTheFlagKeepsBodyLengthAndTheTagIsTheHmacOfAllButItself) {
  const Bytes plain = ping();
  const Bytes d = signed_copy(plain);
  ASSERT_EQ(d.size(), plain.size() + kTrailerSize);
  EXPECT_EQ(d[6] | (d[7] << 8), kFlagSigned);
  EXPECT_EQ(d[4] | (d[5] << 8), 4);  // body_length still counts only the body
  EXPECT_TRUE(std::equal(plain.begin() + 8, plain.end(), d.begin() + 8));
  const auto tag = hmac_sha256(kKey, std::span(d).first(d.size() - kTagSize));
  EXPECT_TRUE(std::equal(tag.begin(), tag.end(), d.end() - kTagSize));
}

TEST(AuthSign, RefusesWhatDoesNotFit) {
  const DatagramSigner s(kKey);
  Bytes small = ping();  // no room for the trailer
  EXPECT_EQ(s.sign(small, small.size(), kWall), 0u);
  Bytes big(kMaxDatagram + 100);
  EXPECT_EQ(s.sign(big, kMaxDatagram - kTrailerSize + 1, kWall), 0u);  // past kMaxDatagram
  EXPECT_EQ(s.sign(big, kHeaderSize - 1, kWall), 0u);                  // not even a header
  EXPECT_EQ(s.sign(big, kMaxDatagram - kTrailerSize, kWall), kMaxDatagram);
}

TEST(AuthVerify, RoundTripGivesTheDatagramThatDecodes) {
  DatagramVerifier v(kKey);
  const Bytes d = signed_copy(ping());
  const Verdict r = v.verify(d, kWall);
  ASSERT_EQ(r.result, AuthResult::kOk);
  EXPECT_EQ(r.payload_size, 28u);
  const Decoded m = decode(std::span(d).first(r.payload_size));
  ASSERT_TRUE(m.ok()) << to_string(m.error);
  EXPECT_EQ(m.header.flags, kFlagSigned);
  EXPECT_EQ(m.header.seq, 42u);
  EXPECT_EQ(std::get<Ping>(m.message).ping_id, 7u);
}

TEST(AuthVerify, EverySingleBitFlipIsRejected) {
  const Bytes good = signed_copy(ping());
  int flips = 0;
  for (std::size_t i = 0; i < good.size(); ++i)
    for (int b = 0; b < 8; ++b) {
      DatagramVerifier v(kKey);
      Bytes d = good;
      d[i] ^= static_cast<std::uint8_t>(1 << b);
      const AuthResult r = v.verify(d, kWall).result;
      EXPECT_NE(r, AuthResult::kOk) << "byte " << i << " bit " << b;
      // The flag bit makes it unsigned, body_length makes it malformed; the rest is the tag.
      if (i >= 8) {
        EXPECT_EQ(r, AuthResult::kBadTag) << "byte " << i << " bit " << b;
      }
      ++flips;
    }
  EXPECT_EQ(flips, 68 * 8);
}

TEST(AuthVerify, AnotherKeyIsABadTag) {
  DatagramVerifier v(kKey);
  const Bytes d = signed_copy(ping(), kWall, key_of("another-lab-key-0123456789abcdef"));
  EXPECT_EQ(v.verify(d, kWall).result, AuthResult::kBadTag);
  // A key that is a prefix of the real one is another key too.
  const Bytes e = signed_copy(ping(), kWall, key_of("testbed-lab-key-0123456789abcde"));
  EXPECT_EQ(v.verify(e, kWall).result, AuthResult::kBadTag);
}

TEST(AuthVerify, TruncatedOrPaddedIsMalformed) {
  const Bytes good = signed_copy(ping());
  for (std::size_t cut = 1; cut <= kTrailerSize; ++cut) {
    DatagramVerifier v(kKey);
    const Bytes d(good.begin(), good.end() - static_cast<std::ptrdiff_t>(cut));
    EXPECT_EQ(v.verify(d, kWall).result, AuthResult::kMalformed) << "cut " << cut;
  }
  DatagramVerifier v(kKey);
  Bytes padded = good;
  padded.push_back(0);
  EXPECT_EQ(v.verify(padded, kWall).result, AuthResult::kMalformed);
  EXPECT_EQ(v.verify(Bytes(good.begin(), good.begin() + 10), kWall).result, AuthResult::kMalformed);
  Bytes huge(kMaxDatagram + 1);
  std::copy(good.begin(), good.begin() + kHeaderSize, huge.begin());
  EXPECT_EQ(v.verify(huge, kWall).result, AuthResult::kMalformed);
  // The good one still verifies after all that.
  EXPECT_EQ(v.verify(good, kWall).result, AuthResult::kOk);
}

TEST(AuthVerify, UnsignedIsUnsigned) {
  DatagramVerifier v(kKey);
  EXPECT_EQ(v.verify(ping(), kWall).result, AuthResult::kUnsigned);
  // An unsigned datagram with a trailer glued on is still unsigned: the flag says so.
  Bytes d = signed_copy(ping());
  d[6] = 0;
  EXPECT_EQ(v.verify(d, kWall).result, AuthResult::kUnsigned);
}

TEST(AuthVerify, WallTimeWithinTheWindowIsFreshOneNanosecondBeyondIsStale) {
  const std::int64_t w = kReplayWindowNs;
  const struct {
    std::int64_t receiver_minus_sender;
    AuthResult expected;
  } cases[] = {{0, AuthResult::kOk},         {w, AuthResult::kOk},
               {-w, AuthResult::kOk},        {w + 1, AuthResult::kStale},
               {-w - 1, AuthResult::kStale}, {INT64_MAX / 2, AuthResult::kStale}};
  for (const auto& c : cases) {
    DatagramVerifier v(kKey);
    EXPECT_EQ(v.verify(signed_copy(ping()), kWall + c.receiver_minus_sender).result, c.expected)
        << "receiver − sender = " << c.receiver_minus_sender << " ns";
  }
  // The extremes of i64 do not overflow the skew.
  DatagramVerifier v(kKey);
  EXPECT_EQ(v.verify(signed_copy(ping(), INT64_MIN), INT64_MAX).result, AuthResult::kStale);
  EXPECT_EQ(v.verify(signed_copy(ping(), INT64_MAX), INT64_MIN).result, AuthResult::kStale);
}

TEST(AuthReplay, TheSameDatagramTwiceIsAReplayAnotherSendTimeIsNot) {
  DatagramVerifier v(kKey);
  const Bytes d = signed_copy(ping(42, 1000));
  EXPECT_EQ(v.verify(d, kWall).result, AuthResult::kOk);
  EXPECT_EQ(v.verify(d, kWall).result, AuthResult::kReplayed);
  EXPECT_EQ(v.verify(d, kWall + kReplayWindowNs).result, AuthResult::kReplayed);
  // The same seq with another send_time_ns (a restarted sender), or another wall time: new.
  EXPECT_EQ(v.verify(signed_copy(ping(42, 1001)), kWall).result, AuthResult::kOk);
  EXPECT_EQ(v.verify(signed_copy(ping(42, 1000), kWall + 1), kWall).result, AuthResult::kOk);
  EXPECT_EQ(v.verify(signed_copy(ping(42, 1000, 4)), kWall).result,
            AuthResult::kOk);  // another sender
  EXPECT_EQ(v.remembered(), 4u);
}

TEST(AuthReplay, TheCacheForgetsAfterTheWindowWhenAReplayIsStaleAnyway) {
  DatagramVerifier v(kKey);
  const Bytes d = signed_copy(ping(1, 1), kWall);
  ASSERT_EQ(v.verify(d, kWall).result, AuthResult::kOk);
  // Just past the window the copy is stale, and the cache lets it go on the next arrival.
  EXPECT_EQ(v.verify(d, kWall + kReplayWindowNs + 1).result, AuthResult::kStale);
  EXPECT_EQ(
      v.verify(signed_copy(ping(2, 2), kWall + kReplayWindowNs + 1), kWall + kReplayWindowNs + 1)
          .result,
      AuthResult::kOk);
  EXPECT_EQ(v.remembered(), 1u);
  // Datagrams taken keep the cache bounded by the window: a steady 1 kHz for 10 s keeps
  // about 2 s of them.
  DatagramVerifier w(kKey);
  for (int i = 0; i < 10'000; ++i) {
    const std::int64_t t = kWall + std::int64_t{i} * 1'000'000;
    ASSERT_EQ(w.verify(signed_copy(ping(static_cast<std::uint32_t>(i), i), t), t).result,
              AuthResult::kOk);
  }
  EXPECT_LE(w.remembered(), 2'001u);
  EXPECT_GE(w.remembered(), 2'000u);
}

TEST(AuthReplay, PastTheCapNewDatagramsAreDroppedAsCacheFullUntilOldOnesExpire) {
  DatagramVerifier v(kKey, ReplayConfig{.window_ns = kReplayWindowNs, .max_entries = 3});
  for (std::uint32_t i = 0; i < 3; ++i)
    ASSERT_EQ(v.verify(signed_copy(ping(i, i)), kWall).result, AuthResult::kOk);
  const Bytes fourth = signed_copy(ping(3, 3));
  EXPECT_EQ(v.verify(fourth, kWall).result, AuthResult::kCacheFull);
  EXPECT_EQ(v.verify(signed_copy(ping(0, 0)), kWall).result, AuthResult::kReplayed);  // still known
  EXPECT_EQ(v.remembered(), 3u);
  // Once the first three are older than the window, there is room again.
  const Bytes later = signed_copy(ping(4, 4), kWall + kReplayWindowNs + 1);
  EXPECT_EQ(v.verify(later, kWall + kReplayWindowNs + 1).result, AuthResult::kOk);
  EXPECT_EQ(v.remembered(), 1u);
  EXPECT_EQ(kReplayCacheMax, 65'536u);
}

TEST(AuthSide, WithoutAKeyUnsignedPassesSignedIsNoKeyAndEveryResultIsCounted) {
  DatagramAuth none;
  EXPECT_FALSE(none.has_key());
  const Bytes plain = ping();
  Verdict r = none.open(plain, kWall);
  EXPECT_EQ(r.result, AuthResult::kOk);
  EXPECT_EQ(r.payload_size, plain.size());
  EXPECT_EQ(none.open(signed_copy(plain), kWall).result, AuthResult::kNoKey);
  Bytes buf(kMaxDatagram);
  std::copy(plain.begin(), plain.end(), buf.begin());
  EXPECT_EQ(none.seal(buf, plain.size(), kWall), plain.size());  // unsigned, unchanged
  EXPECT_EQ(buf[6], 0);

  DatagramAuth with(kKey);
  EXPECT_TRUE(with.has_key());
  const std::size_t n = with.seal(buf, plain.size(), kWall);
  ASSERT_EQ(n, plain.size() + kTrailerSize);
  const Bytes sealed(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
  EXPECT_EQ(sealed, signed_copy(plain));
  EXPECT_EQ(with.open(sealed, kWall).result, AuthResult::kOk);
  EXPECT_EQ(with.open(sealed, kWall).result, AuthResult::kReplayed);
  EXPECT_EQ(with.open(plain, kWall).result, AuthResult::kUnsigned);
  EXPECT_EQ(with.open(sealed, kWall + 3 * kReplayWindowNs).result, AuthResult::kStale);
  EXPECT_EQ(with.open(signed_copy(plain, kWall, key_of("another-lab-key-0123456789abcdef")), kWall)
                .result,
            AuthResult::kBadTag);
  EXPECT_EQ(with.open(Bytes(3), kWall).result, AuthResult::kMalformed);
  const AuthCounts c = with.counts();
  EXPECT_EQ(c[AuthResult::kOk], 1u);
  EXPECT_EQ(c[AuthResult::kReplayed], 1u);
  EXPECT_EQ(c[AuthResult::kUnsigned], 1u);
  EXPECT_EQ(c[AuthResult::kStale], 1u);
  EXPECT_EQ(c[AuthResult::kBadTag], 1u);
  EXPECT_EQ(c[AuthResult::kMalformed], 1u);
  EXPECT_EQ(c[AuthResult::kNoKey], 0u);
  EXPECT_EQ(none.counts()[AuthResult::kNoKey], 1u);
  EXPECT_EQ(none.counts()[AuthResult::kOk], 1u);
}

TEST(AuthSide, ResultNames) {
  const char* names[] = {"ok",    "unsigned", "malformed",  "bad_tag",
                         "stale", "replayed", "cache_full", "no_key"};
  for (std::size_t i = 0; i < kAuthResults; ++i)
    EXPECT_STREQ(to_string(static_cast<AuthResult>(i)), names[i]);
}

// ---------------------------------------------------------------- the key file

class KeyFile : public ::testing::Test {
 protected:
  KeyFile() : dir_(fs::temp_directory_path() / ("testbed_auth_" + std::to_string(getpid()))) {
    fs::create_directories(dir_);
  }
  ~KeyFile() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& bytes, mode_t mode) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << bytes;
    ::chmod(p.c_str(), mode);
    return p.string();
  }
  // The message load_key_file refuses `path` with ("" if it takes it).
  static std::string refusal(const std::string& path) {
    try {
      load_key_file(path);
    } catch (const KeyFileError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

const std::string kHexKey =
    "3f1e0a5b9c2d7e8f00112233445566778899aabbccddeeff0102030405060708";  // 64

TEST_F(KeyFile, TakesTheFileBytesWithoutOneTrailingNewline) {
  const AuthKey k = load_key_file(write("lab.key", kHexKey + "\n", 0600));
  EXPECT_EQ(k.bytes, Bytes(kHexKey.begin(), kHexKey.end()));
  EXPECT_EQ(load_key_file(write("crlf.key", kHexKey + "\r\n", 0400)).bytes.size(), 64u);
  EXPECT_EQ(load_key_file(write("raw.key", std::string(32, '\0'), 0600)).bytes, Bytes(32, 0));
}

TEST_F(KeyFile, RefusesAFileOthersCanReadOrWrite) {
  for (mode_t m : {0644, 0640, 0604, 0602, 0620, 0660}) {
    const std::string p = write("open.key", kHexKey, m);
    const std::string why = refusal(p);
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(m));
    EXPECT_NE(why.find("readable or writable by group or others (mode " + std::string(mode) + ")"),
              std::string::npos)
        << why;
    EXPECT_NE(why.find("chmod 600 " + p), std::string::npos) << why;
    EXPECT_NE(why.find("key file " + p + ": "), std::string::npos) << why;
  }
}

TEST_F(KeyFile, RefusesAShortOneAMissingOneAndADirectory) {
  const std::string shorter = refusal(write("short.key", std::string(31, 'k') + "\n", 0600));
  EXPECT_NE(shorter.find("too short: 31 bytes, at least 32"), std::string::npos) << shorter;
  EXPECT_NE(refusal(write("empty.key", "", 0600)).find("too short: 0 bytes"), std::string::npos);
  const std::string missing = refusal((dir_ / "nope.key").string());
  EXPECT_NE(missing.find("nope.key: cannot open: No such file or directory"), std::string::npos)
      << missing;
  const std::string dir = refusal(dir_.string());
  EXPECT_NE(dir.find("not a regular file"), std::string::npos) << dir;
  const std::string big = refusal(write("big.key", std::string(kKeyMaxSize + 1, 'k'), 0600));
  EXPECT_NE(big.find("too long"), std::string::npos) << big;
}

}  // namespace
}  // namespace testbed::protocol
