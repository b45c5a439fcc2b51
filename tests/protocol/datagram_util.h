// A datagram as a sender would put it on the wire, for the tests that feed the hub or a
// daemon by hand (tests/server/hub_datagram_test.cpp, tests/robot_client/daemon_datagram_test.cpp).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "protocol/clock.h"
#include "protocol/messages.h"

namespace testbed::protocol {

// `m` with a header from `sender`, sequence number `seq`, sent now (monotonic clock).
inline std::vector<std::uint8_t> datagram_of(const Message& m, std::uint32_t sender, std::uint32_t seq) {
  std::array<std::uint8_t, kMaxDatagram> buf{};
  Header h;
  h.sender = sender;
  h.seq = seq;
  h.send_time_ns = monotonic_ns();
  const std::size_t n = encode(h, m, buf);
  return {buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n)};
}

}  // namespace testbed::protocol
