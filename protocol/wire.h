// Little-endian fixed-layout encoding with bounds checks, for the UDP protocol.
// A Writer appends to a fixed buffer and fails (never overflows) when it is full; a
// Reader never reads past the end of the datagram and reports the first short read.
#pragma once

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <type_traits>

namespace testbed::protocol {

static_assert(std::endian::native == std::endian::little,
              "the wire format is little-endian; add byte swapping for this host");

// A short string carried as a length byte and up to N bytes (no terminator on the wire).
template <std::size_t N>
struct FixedString {
  std::array<char, N> data{};
  std::uint8_t size = 0;

  FixedString() = default;
  FixedString(std::string_view s) { assign(s); }  // NOLINT: implicit on purpose
  // Returns false (and stores nothing) if s is longer than N.
  bool assign(std::string_view s) {
    if (s.size() > N) return false;
    std::memcpy(data.data(), s.data(), s.size());
    size = static_cast<std::uint8_t>(s.size());
    return true;
  }
  std::string_view view() const { return {data.data(), size}; }
  std::string str() const { return std::string(view()); }
  bool operator==(const FixedString& o) const { return view() == o.view(); }
};

class Writer {
 public:
  explicit Writer(std::span<std::uint8_t> buf) : buf_(buf) {}
  template <class T>
    requires std::is_arithmetic_v<T> || std::is_enum_v<T>
  void operator()(const T& v) {
    put(&v, sizeof v);
  }
  template <std::size_t N>
  void operator()(const FixedString<N>& s) {
    (*this)(s.size);
    put(s.data.data(), s.size);
  }
  template <class T, std::size_t N>
  void operator()(const std::array<T, N>& a) {
    for (const T& v : a) (*this)(v);
  }
  bool ok() const { return ok_; }
  std::size_t size() const { return pos_; }

 private:
  void put(const void* p, std::size_t n) {
    if (!ok_ || buf_.size() - pos_ < n) {
      ok_ = false;
      return;
    }
    std::memcpy(buf_.data() + pos_, p, n);
    pos_ += n;
  }
  std::span<std::uint8_t> buf_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> buf) : buf_(buf) {}
  template <class T>
    requires std::is_arithmetic_v<T>
  void operator()(T& v) {
    get(&v, sizeof v);
  }
  template <class T>
    requires std::is_enum_v<T>
  void operator()(T& v) {
    std::underlying_type_t<T> raw{};
    get(&raw, sizeof raw);
    v = static_cast<T>(raw);
  }
  template <std::size_t N>
  void operator()(FixedString<N>& s) {
    std::uint8_t n = 0;
    (*this)(n);
    if (n > N) {
      ok_ = false;
      return;
    }
    s.size = n;
    get(s.data.data(), n);
    if (!ok_) s.size = 0;
  }
  template <class T, std::size_t N>
  void operator()(std::array<T, N>& a) {
    for (T& v : a) (*this)(v);
  }
  bool ok() const { return ok_; }
  std::size_t remaining() const { return buf_.size() - pos_; }

 private:
  void get(void* p, std::size_t n) {
    if (!ok_ || buf_.size() - pos_ < n) {
      ok_ = false;
      std::memset(p, 0, n);
      return;
    }
    std::memcpy(p, buf_.data() + pos_, n);
    pos_ += n;
  }
  std::span<const std::uint8_t> buf_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

}  // namespace testbed::protocol
