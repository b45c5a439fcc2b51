#include "scenario/reader.h"

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <memory>

namespace testbed::scenario {
namespace {

[[noreturn]] void cannot_read(const std::string& path) {
  throw ScenarioError(path, "", std::string("cannot read file: ") + std::strerror(errno));
}

}  // namespace

std::string num(double v) {
  char buf[32];
  return std::string(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
}

// 'text', escaped so that a message stays one line.
std::string in_quotes(const std::string& s) {
  std::string d = nlohmann::json(s).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  d.front() = d.back() = '\'';
  return d;
}

bool valid_name(const std::string& s) {
  return !s.empty() && s.size() <= kMaxNameLength && std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-';
  });
}

// "lo..hi unit", the form of every range in a message.
std::string range(double lo, double hi, std::string_view unit) {
  return num(lo) + ".." + num(hi) + (unit.empty() ? "" : " ") + std::string(unit);
}

std::string agent_path(std::size_t i, const char* field) {
  return "agents[" + std::to_string(i) + "]." + field;
}

std::string read_text(const std::string& path) {
  struct Closer {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  errno = 0;
  std::unique_ptr<std::FILE, Closer> f(std::fopen(path.c_str(), "rb"));
  if (!f) cannot_read(path);
  std::string text;
  char buf[1 << 16];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f.get())) > 0;) text.append(buf, n);
  if (std::ferror(f.get())) cannot_read(path);
  return text;
}

}  // namespace testbed::scenario
