#include "server/auth_token.h"

#include <fcntl.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string_view>

namespace testbed::server {
namespace {

namespace fs = std::filesystem;

std::string quoted(const fs::path& p) { return "token file '" + p.string() + "'"; }

std::string errno_text() { return std::strerror(errno); }

class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

std::string read_all(int fd, const fs::path& path) {
  std::string text;
  char buf[512];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw TokenError(quoted(path) + ": cannot read: " + errno_text());
    if (n == 0) return text;
    text.append(buf, static_cast<std::size_t>(n));
    if (text.size() > 4096) throw TokenError(quoted(path) + ": over 4096 bytes: not a token file");
  }
}

std::string random_hex(std::size_t bytes) {
  std::string raw(bytes, '\0');
  for (std::size_t got = 0; got < bytes;) {
    const ssize_t n = ::getrandom(raw.data() + got, bytes - got, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw TokenError("cannot get random bytes for a token: " + errno_text());
    got += static_cast<std::size_t>(n);
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  for (const char c : raw) {
    const auto b = static_cast<unsigned char>(c);
    hex += kHex[b >> 4];
    hex += kHex[b & 15];
  }
  return hex;
}

void write_all(int fd, std::string_view text, const fs::path& path) {
  while (!text.empty()) {
    const ssize_t n = ::write(fd, text.data(), text.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw TokenError(quoted(path) + ": cannot write: " + errno_text());
    text.remove_prefix(static_cast<std::size_t>(n));
  }
}

// Creates the file; false if it appeared meanwhile (another server starting).
bool create(const fs::path& path, const std::string& token) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0 && errno == EEXIST) return false;
  if (fd < 0) throw TokenError(quoted(path) + ": cannot create: " + errno_text());
  const Fd guard(fd);
  try {
    write_all(fd, token + "\n", path);
    if (::fsync(fd) != 0) throw TokenError(quoted(path) + ": cannot sync: " + errno_text());
  } catch (...) {
    ::unlink(path.c_str());
    throw;
  }
  return true;
}

}  // namespace

TokenFile load_token(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY);
  if (fd < 0 && errno == ENOENT)
    throw TokenError(quoted(path) + " does not exist (give an existing file, or leave out "
                     "--token-file to have one made beside the database)");
  if (fd < 0) throw TokenError(quoted(path) + ": cannot open: " + errno_text());
  const Fd guard(fd);
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw TokenError(quoted(path) + ": cannot stat: " + errno_text());
  if (!S_ISREG(st.st_mode)) throw TokenError(quoted(path) + " is not a regular file");
  if ((st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%03o", static_cast<unsigned>(st.st_mode & 0777));
    throw TokenError(quoted(path) + " has mode " + mode +
                     ": it must be readable by its owner only (chmod 600 '" + path.string() + "')");
  }
  const std::string text = read_all(fd, path);
  const std::string token = text.substr(0, text.find('\n'));
  for (const char c : token)
    if (c <= ' ' || c > '~')
      throw TokenError(quoted(path) + ": the token must be printable ASCII without spaces "
                       "on the first line");
  if (token.size() < kMinTokenLength)
    throw TokenError(quoted(path) + ": the token has " + std::to_string(token.size()) +
                     " characters, at least " + std::to_string(kMinTokenLength) +
                     " are needed (delete the file to have a new one made)");
  return {path, token, false};
}

TokenFile load_or_create_token(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(path, ec))) {
    const std::string token = random_hex(32);
    if (create(path, token)) return {path, token, true};
  }
  return load_token(path);
}

fs::path default_token_path(const std::string& db_path) {
  if (db_path.empty() || db_path == ":memory:" || db_path.starts_with("file:"))
    return "testbed.token";
  return fs::path(db_path).parent_path() / "testbed.token";
}

bool tokens_equal(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

}  // namespace testbed::server
