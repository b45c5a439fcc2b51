// The server's bearer token (docs/api.md, "Authorization"): a file readable by its owner
// only, created with a fresh random token at first start, reused afterwards.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>

namespace testbed::server {

// A token file that cannot be used or created; the message names the file and the fix.
struct TokenError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

inline constexpr std::size_t kMinTokenLength = 32;  // characters

struct TokenFile {
  std::filesystem::path path;
  std::string token;     // printable ASCII, no spaces, >= kMinTokenLength characters
  bool created = false;  // made by this call
};

// Reads the token at `path`: a regular file (symlinks followed) with no permission for
// group or others (mode & 077 == 0), holding one token on its first line. Throws
// TokenError when the file is missing, unreadable, too open or the token too short.
TokenFile load_token(const std::filesystem::path& path);

// As load_token if `path` exists; else creates it (O_CREAT | O_EXCL, mode 0600) with 32
// random bytes from getrandom(2) as 64 lower-case hex digits and a newline.
TokenFile load_or_create_token(const std::filesystem::path& path);

// Where the token lives by default: testbed.token beside the database `db_path`, or in
// the working directory for an in-memory database (":memory:", "file:...") or a bare
// file name.
std::filesystem::path default_token_path(const std::string& db_path);

// Equal strings, in a time that depends on their lengths only.
bool tokens_equal(std::string_view a, std::string_view b);

}  // namespace testbed::server
