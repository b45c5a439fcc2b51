// What fuzz_protocol_decoder asserts about one input, shared with its regression test
// (tests/protocol/fuzz_regression_test.cpp) so a saved crash replays the same checks.
#pragma once

#include <array>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <type_traits>
#include <variant>

#include "protocol/messages.h"

namespace testbed::fuzz {

// Decodes `datagram` and returns which guarantee of docs/protocol.md it broke, or "" if
// none: a datagram that decodes names its message's type in the header, has the body size
// of its layout, re-encodes to exactly the same bytes, and every enum in it has a name.
inline std::string check_datagram(std::span<const std::uint8_t> datagram) {
  using namespace protocol;
  const Decoded d = decode(datagram);
  if (to_string(d.error)[0] == '?') return "a DecodeError without a name";
  if (!d.ok()) return "";
  const MsgType held =
      std::visit([](const auto& m) { return std::decay_t<decltype(m)>::kType; }, d.message);
  if (held != d.header.type) return "the header's type differs from the decoded message";
  if (to_string(held)[0] == '?') return "decoded an unnamed message type";
  if (const auto* s = std::get_if<State>(&d.message))
    if (to_string(s->mode)[0] == '?' || to_string(s->stop_reason)[0] == '?')
      return "decoded a STATE with an unnamed mode or stop reason";
  if (const auto* a = std::get_if<Ack>(&d.message))
    if (to_string(a->acked_type)[0] == '?') return "decoded an ACK of an unnamed type";
  if (kHeaderSize + body_size(d.message) != datagram.size())
    return "body_size differs from the datagram";
  std::array<std::uint8_t, kMaxDatagram> out{};
  const std::size_t n = encode(d.header, d.message, out);
  if (n != datagram.size() || std::memcmp(out.data(), datagram.data(), n) != 0)
    return "a decoded datagram did not re-encode to the same bytes";
  return "";
}

}  // namespace testbed::fuzz
