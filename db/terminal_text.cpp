#include "db/terminal_text.h"

#include <cstdio>

namespace testbed::db {
namespace {

// Length of the well-formed UTF-8 sequence at s[i] (1..4), or 0 if there is none.
std::size_t utf8_length(std::string_view s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[i + k]); };
  const unsigned char c = b(0);
  const std::size_t n = c < 0x80             ? 1
                        : (c & 0xE0) == 0xC0 ? 2
                        : (c & 0xF0) == 0xE0 ? 3
                        : (c & 0xF8) == 0xF0 ? 4
                                             : 0;
  if (n == 0 || i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k)
    if ((b(k) & 0xC0) != 0x80) return 0;
  // Overlong forms, surrogates and code points past U+10FFFF are not UTF-8.
  if (n == 2 && c < 0xC2) return 0;
  if (n == 3 && ((c == 0xE0 && b(1) < 0xA0) || (c == 0xED && b(1) >= 0xA0))) return 0;
  if (n == 4 && ((c == 0xF0 && b(1) < 0x90) || c > 0xF4 || (c == 0xF4 && b(1) >= 0x90))) return 0;
  return n;
}

std::string hex(const char* format, unsigned v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// Calls `piece(text, columns)` for each character of `s` as shown: a printable code point
// (1 column) or its escape (2 to 6 columns).
template <class F>
void for_each_shown(std::string_view s, F piece) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const std::size_t n = utf8_length(s, i);
    std::string esc;
    if (n == 0) {
      esc = hex("\\x%02x", c);  // not UTF-8
    } else if (n == 1) {
      switch (c) {
        case '\0':
          esc = "\\0";
          break;
        case '\t':
          esc = "\\t";
          break;
        case '\n':
          esc = "\\n";
          break;
        case '\r':
          esc = "\\r";
          break;
        case '\\':
          esc = "\\\\";
          break;
        default:
          if (c < 0x20 || c == 0x7F) esc = hex("\\x%02x", c);
      }
    } else if (n == 2 && c == 0xC2 && static_cast<unsigned char>(s[i + 1]) < 0xA0) {
      esc = hex("\\u%04x", static_cast<unsigned char>(s[i + 1]));  // C1: U+0080..U+009F
    }
    if (esc.empty())
      piece(s.substr(i, n), 1);
    else
      piece(std::string_view(esc), esc.size());
    i += n == 0 ? 1 : n;
  }
}

}  // namespace

std::string terminal_safe(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for_each_shown(s, [&](std::string_view piece, std::size_t) { out.append(piece); });
  return out;
}

std::string column(std::string_view s, std::size_t width) {
  std::string out;
  std::size_t used = 0;
  bool full = false;
  for_each_shown(s, [&](std::string_view piece, std::size_t columns) {
    if (full || used + columns > width) {
      full = true;  // an escape is never cut in two
      return;
    }
    out.append(piece);
    used += columns;
  });
  return out + std::string(width - used, ' ');
}

}  // namespace testbed::db
