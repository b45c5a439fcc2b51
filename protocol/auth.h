// Datagram authentication: an HMAC-SHA256 trailer with a per-lab key, and a replay
// window on the sender's wall time and on the datagrams already taken. Byte by byte in
// docs/protocol.md, "Authentication". No IO besides reading the key file; every clock is
// passed in.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <unordered_set>
#include <vector>

namespace testbed::protocol {

inline constexpr std::uint16_t kFlagSigned = 1;            // header `flags` bit 0
inline constexpr std::size_t kTagSize = 32;                // HMAC-SHA256
inline constexpr std::size_t kTrailerSize = 8 + kTagSize;  // wall_time_ns (i64) + tag
inline constexpr std::size_t kKeyMinSize = 32;             // bytes in the key file, at least
inline constexpr std::size_t kKeyMaxSize = 4096;
inline constexpr std::int64_t kReplayWindowNs = 2'000'000'000;  // default ±2 s of wall time
inline constexpr std::size_t kReplayCacheMax = 65'536;          // datagrams remembered, at most

// The wall clock (CLOCK_REALTIME) every trailer's wall_time_ns is read from [ns since
// 1970]. Lab hosts keep it in step with NTP; see the replay window.
std::int64_t wall_ns();

// A refused key file; what() names the file and the reason.
struct KeyFileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The per-lab key: the key file's bytes.
struct AuthKey {
  std::vector<std::uint8_t> bytes;
};

// Reads a key file. Refuses (KeyFileError) a file that is missing, not a regular file,
// readable or writable by group or others (mode & 077), shorter than kKeyMinSize bytes or
// longer than kKeyMaxSize once one trailing newline ("\n" or "\r\n") is stripped.
AuthKey load_key_file(const std::string& path);

// Why a received datagram was taken or dropped.
enum class AuthResult : std::uint8_t {
  kOk = 0,     // signed with the key, fresh, not seen before
  kUnsigned,   // no signed flag, and this side has a key
  kMalformed,  // too short for a header or a trailer, too long, or body_length wrong
  kBadTag,     // the tag does not match (another key, or altered bytes)
  kStale,      // wall_time_ns further than the window from this side's wall clock
  kReplayed,   // the same datagram taken before, within the window
  kCacheFull,  // the replay cache holds kReplayCacheMax datagrams: dropped, not proven new
  kNoKey,      // signed, but this side has no key
};
inline constexpr std::size_t kAuthResults = 8;
// "ok", "unsigned", "malformed", "bad_tag", "stale", "replayed", "cache_full", "no_key".
const char* to_string(AuthResult r);

// HMAC-SHA256 of `data` with `key` (exposed for the documentation's example and tests).
std::array<std::uint8_t, kTagSize> hmac_sha256(const AuthKey& key,
                                               std::span<const std::uint8_t> data);

// Signs datagrams. Stateless once built: sign() may be called from several threads.
class DatagramSigner {
 public:
  explicit DatagramSigner(AuthKey key);
  // `buf` holds a datagram of `len` bytes (header and body, as encode wrote them). Sets the
  // signed flag and appends the trailer: wall_time_ns, then the tag over bytes
  // [0, len + 8). Returns the new length (len + kTrailerSize), or 0 if len is shorter than
  // a header or the result would not fit in `buf` or in kMaxDatagram.
  std::size_t sign(std::span<std::uint8_t> buf, std::size_t len, std::int64_t wall_time_ns) const;

 private:
  AuthKey key_;
};

struct ReplayConfig {
  std::int64_t window_ns = kReplayWindowNs;  // accepted |receiver wall − sender wall| [ns]
  std::size_t max_entries = kReplayCacheMax;
};

struct Verdict {
  AuthResult result = AuthResult::kMalformed;
  std::size_t payload_size = 0;  // header + body, for decode(); 0 unless kOk
  bool ok() const { return result == AuthResult::kOk; }
};

// Verifies datagrams and remembers the ones taken over the window. One thread.
class DatagramVerifier {
 public:
  explicit DatagramVerifier(AuthKey key, ReplayConfig config = {});
  // `now_wall_ns`: this side's wall clock at arrival. Checks, in this order: layout
  // (kMalformed; kUnsigned without the flag), tag (kBadTag, constant-time compare), wall
  // time (kStale), then the cache (kReplayed, kCacheFull). Only a kOk datagram is
  // remembered.
  Verdict verify(std::span<const std::uint8_t> datagram, std::int64_t now_wall_ns);
  std::size_t remembered() const { return seen_.size(); }

 private:
  using Id = std::array<std::uint8_t, 16>;  // the first 16 bytes of the tag
  struct IdHash {
    std::size_t operator()(const Id& id) const;
  };
  struct Entry {
    std::int64_t wall_time_ns;
    Id id;
  };
  void expire(std::int64_t now_wall_ns);

  AuthKey key_;
  ReplayConfig cfg_;
  std::unordered_set<Id, IdHash> seen_;
  std::deque<Entry> order_;  // arrival order
};

// Counts by AuthResult, readable from any thread.
struct AuthCounts {
  std::array<std::uint64_t, kAuthResults> n{};
  std::uint64_t operator[](AuthResult r) const { return n[static_cast<std::size_t>(r)]; }
};

// One side's datagram authentication: with a key it signs what it sends and verifies what
// it receives; without one it sends unsigned and drops signed datagrams (kNoKey). Counts
// every received datagram by result. seal() may be called from any thread, open() from
// one.
class DatagramAuth {
 public:
  DatagramAuth() = default;  // no key
  explicit DatagramAuth(AuthKey key, ReplayConfig config = {});
  bool has_key() const { return signer_ != nullptr; }
  // Signs the datagram of `len` bytes in `buf` (with a key), or leaves it (without).
  // Returns the length to send, 0 if it does not fit.
  std::size_t seal(std::span<std::uint8_t> buf, std::size_t len, std::int64_t wall_time_ns) const;
  // Verifies a received datagram (with a key); without one, passes an unsigned datagram
  // whole and refuses a signed one. Counts the result.
  Verdict open(std::span<const std::uint8_t> datagram, std::int64_t now_wall_ns);
  AuthCounts counts() const;

 private:
  std::unique_ptr<const DatagramSigner> signer_;
  std::unique_ptr<DatagramVerifier> verifier_;
  std::array<std::atomic<std::uint64_t>, kAuthResults> counts_{};
};

}  // namespace testbed::protocol
