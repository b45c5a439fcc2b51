#include "protocol/auth.h"

#include <fcntl.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>

#include "protocol/messages.h"

namespace testbed::protocol {

namespace {

constexpr std::size_t kFlagsAt = 6, kBodyLengthAt = 4;

std::uint16_t get_u16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::int64_t get_i64(const std::uint8_t* p) {
  std::int64_t v = 0;
  std::memcpy(&v, p, sizeof v);  // the wire is little-endian, and so is the host (wire.h)
  return v;
}

std::string mode_text(mode_t m) {
  char s[8];
  std::snprintf(s, sizeof s, "%04o", static_cast<unsigned>(m & 07777));
  return s;
}

}  // namespace

std::int64_t wall_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

const char* to_string(AuthResult r) {
  switch (r) {
    case AuthResult::kOk:
      return "ok";
    case AuthResult::kUnsigned:
      return "unsigned";
    case AuthResult::kMalformed:
      return "malformed";
    case AuthResult::kBadTag:
      return "bad_tag";
    case AuthResult::kStale:
      return "stale";
    case AuthResult::kReplayed:
      return "replayed";
    case AuthResult::kCacheFull:
      return "cache_full";
    case AuthResult::kNoKey:
      return "no_key";
  }
  return "?";
}

AuthKey load_key_file(const std::string& path) {
  auto fail = [&](const std::string& why) { throw KeyFileError("key file " + path + ": " + why); };
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) fail(std::string("cannot open: ") + std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) fail(std::string("cannot stat: ") + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) fail("not a regular file");
  if (st.st_mode & 077)
    fail("readable or writable by group or others (mode " + mode_text(st.st_mode) +
         "); it must be readable by its owner only: chmod 600 " + path);
  AuthKey key;
  std::uint8_t chunk[512];
  for (;;) {
    const ssize_t n = ::read(fd, chunk, sizeof chunk);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail(std::string("cannot read: ") + std::strerror(errno));
    if (n == 0) break;
    key.bytes.insert(key.bytes.end(), chunk, chunk + n);
    if (key.bytes.size() > kKeyMaxSize + 2) break;
  }
  if (!key.bytes.empty() && key.bytes.back() == '\n') key.bytes.pop_back();
  if (!key.bytes.empty() && key.bytes.back() == '\r') key.bytes.pop_back();
  if (key.bytes.size() < kKeyMinSize)
    fail("too short: " + std::to_string(key.bytes.size()) + " bytes, at least " +
         std::to_string(kKeyMinSize) +
         " are needed (make one with: head -c 32 /dev/urandom | "
         "xxd -p -c 64 > FILE; chmod 600 FILE)");
  if (key.bytes.size() > kKeyMaxSize)
    fail("too long: at most " + std::to_string(kKeyMaxSize) + " bytes");
  return key;
}

std::array<std::uint8_t, kTagSize> hmac_sha256(const AuthKey& key,
                                               std::span<const std::uint8_t> data) {
  std::array<std::uint8_t, kTagSize> tag{};
  unsigned int len = 0;
  // An empty key would be a null pointer: HMAC takes a zero-length key with any pointer.
  static const std::uint8_t kNone = 0;
  const std::uint8_t* k = key.bytes.empty() ? &kNone : key.bytes.data();
  if (!HMAC(EVP_sha256(), k, static_cast<int>(key.bytes.size()), data.data(), data.size(),
            tag.data(), &len) ||
      len != kTagSize)
    tag.fill(0);  // cannot happen with SHA-256; a zero tag never verifies a real datagram
  return tag;
}

// ---------------------------------------------------------------- signing

DatagramSigner::DatagramSigner(AuthKey key) : key_(std::move(key)) {}

std::size_t DatagramSigner::sign(std::span<std::uint8_t> buf, std::size_t len,
                                 std::int64_t wall_time_ns) const {
  const std::size_t total = len + kTrailerSize;
  if (len < kHeaderSize || len > buf.size() || total > buf.size() || total > kMaxDatagram) return 0;
  std::uint8_t* d = buf.data();
  const std::uint16_t flags = get_u16(d + kFlagsAt) | kFlagSigned;
  d[kFlagsAt] = static_cast<std::uint8_t>(flags & 0xff);
  d[kFlagsAt + 1] = static_cast<std::uint8_t>(flags >> 8);
  std::memcpy(d + len, &wall_time_ns, sizeof wall_time_ns);
  const auto tag = hmac_sha256(key_, {d, len + 8});
  std::memcpy(d + len + 8, tag.data(), kTagSize);
  return total;
}

// ---------------------------------------------------------------- verifying

std::size_t DatagramVerifier::IdHash::operator()(const Id& id) const {
  std::size_t h = 0;  // the tag's bytes are already uniform: take eight of them
  std::memcpy(&h, id.data(), sizeof h);
  return h;
}

DatagramVerifier::DatagramVerifier(AuthKey key, ReplayConfig config)
    : key_(std::move(key)), cfg_(config) {}

void DatagramVerifier::expire(std::int64_t now_wall_ns) {
  // Arrival order is not wall-time order across senders: an entry behind a younger one
  // waits for it (at most one window longer), never leaves early.
  while (!order_.empty() && now_wall_ns - order_.front().wall_time_ns > cfg_.window_ns) {
    seen_.erase(order_.front().id);
    order_.pop_front();
  }
}

Verdict DatagramVerifier::verify(std::span<const std::uint8_t> d, std::int64_t now_wall_ns) {
  if (d.size() < kHeaderSize) return {AuthResult::kMalformed, 0};
  if (!(get_u16(d.data() + kFlagsAt) & kFlagSigned)) return {AuthResult::kUnsigned, 0};
  if (d.size() < kHeaderSize + kTrailerSize || d.size() > kMaxDatagram ||
      get_u16(d.data() + kBodyLengthAt) != d.size() - kHeaderSize - kTrailerSize)
    return {AuthResult::kMalformed, 0};
  const std::size_t payload = d.size() - kTrailerSize;
  const auto tag = hmac_sha256(key_, d.first(payload + 8));
  if (CRYPTO_memcmp(tag.data(), d.data() + payload + 8, kTagSize) != 0)
    return {AuthResult::kBadTag, 0};
  const std::int64_t sent = get_i64(d.data() + payload);
  // |now − sent| without overflow: the difference of two i64 fits in a u64.
  const std::uint64_t skew =
      sent > now_wall_ns
          ? static_cast<std::uint64_t>(sent) - static_cast<std::uint64_t>(now_wall_ns)
          : static_cast<std::uint64_t>(now_wall_ns) - static_cast<std::uint64_t>(sent);
  if (skew > static_cast<std::uint64_t>(cfg_.window_ns)) return {AuthResult::kStale, 0};
  expire(now_wall_ns);
  Id id;
  std::memcpy(id.data(), tag.data(), id.size());
  if (seen_.contains(id)) return {AuthResult::kReplayed, 0};
  if (seen_.size() >= cfg_.max_entries) return {AuthResult::kCacheFull, 0};
  seen_.insert(id);
  order_.push_back({sent, id});
  return {AuthResult::kOk, payload};
}

// ---------------------------------------------------------------- one side

DatagramAuth::DatagramAuth(AuthKey key, ReplayConfig config)
    : signer_(std::make_unique<const DatagramSigner>(key)),
      verifier_(std::make_unique<DatagramVerifier>(std::move(key), config)) {}

std::size_t DatagramAuth::seal(std::span<std::uint8_t> buf, std::size_t len,
                               std::int64_t wall_time_ns) const {
  if (signer_) return signer_->sign(buf, len, wall_time_ns);
  return len <= buf.size() ? len : 0;
}

Verdict DatagramAuth::open(std::span<const std::uint8_t> d, std::int64_t now_wall_ns) {
  Verdict v;
  if (verifier_)
    v = verifier_->verify(d, now_wall_ns);
  else if (d.size() >= kHeaderSize && (get_u16(d.data() + kFlagsAt) & kFlagSigned))
    v = {AuthResult::kNoKey, 0};
  else
    v = {AuthResult::kOk, d.size()};  // unsigned, or too short: decode() judges it
  counts_[static_cast<std::size_t>(v.result)].fetch_add(1, std::memory_order_relaxed);
  return v;
}

AuthCounts DatagramAuth::counts() const {
  AuthCounts c;
  for (std::size_t i = 0; i < kAuthResults; ++i)
    c.n[i] = counts_[i].load(std::memory_order_relaxed);
  return c;
}

}  // namespace testbed::protocol
