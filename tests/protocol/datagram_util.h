// A datagram as a sender would put it on the wire, and a peer on a loopback socket, for the
// tests that feed the hub or a daemon (tests/server/hub_datagram_test.cpp,
// tests/server/hub_estop_test.cpp, tests/robot_client/daemon_datagram_test.cpp,
// tests/robot_client/daemon_operator_estop_test.cpp).
#pragma once

#include <array>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <span>
#include <utility>
#include <variant>
#include <vector>

#include "protocol/auth.h"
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

// The other side of a hub or a daemon (a daemon, the server, an operator's tool) on a
// socket bound to 127.0.0.1: keeps every datagram it receives, decoded (a signed one
// without its trailer: the tests read what was sent, not whether it verifies).
class UdpPeer {
 public:
  explicit UdpPeer(boost::asio::io_context& io)
      : socket(io, boost::asio::ip::udp::endpoint(boost::asio::ip::make_address("127.0.0.1"), 0)) {
    receive();
  }
  UdpPeer(const UdpPeer&) = delete;
  UdpPeer& operator=(const UdpPeer&) = delete;

  void send(std::span<const std::uint8_t> datagram, const boost::asio::ip::udp::endpoint& to) {
    socket.send_to(boost::asio::buffer(datagram.data(), datagram.size()), to);
  }
  void send(const Message& m, std::uint32_t sender, std::uint32_t seq,
            const boost::asio::ip::udp::endpoint& to) {
    send(datagram_of(m, sender, seq), to);
  }
  // Every M received so far, with its header, in arrival order.
  template <class M>
  std::vector<std::pair<Header, M>> all() const {
    std::vector<std::pair<Header, M>> out;
    for (const Decoded& d : got)
      if (const auto* m = std::get_if<M>(&d.message)) out.emplace_back(d.header, *m);
    return out;
  }
  template <class M>
  std::vector<M> messages() const {
    std::vector<M> out;
    for (auto& [h, m] : all<M>()) out.push_back(m);
    return out;
  }

  boost::asio::ip::udp::socket socket;
  std::vector<Decoded> got;
  std::uint32_t id = 0;  // the robot id a hub gave it (WELCOME), when it plays a daemon

 private:
  void receive() {
    socket.async_receive_from(boost::asio::buffer(rx_), from_,
                              [this](boost::system::error_code ec, std::size_t n) {
                                if (ec) return;
                                Decoded d = decode({rx_.data(), n});
                                if (!d.ok() && n > kTrailerSize)
                                  d = decode({rx_.data(), n - kTrailerSize});
                                got.push_back(d);
                                receive();
                              });
  }
  std::array<std::uint8_t, 2048> rx_{};
  boost::asio::ip::udp::endpoint from_;
};

// Runs `io` until `done()` or `hang_guard` (only there so that a broken hub or daemon cannot
// hang ctest: the tests wait for an event, never for a time). Returns done().
template <class Predicate>
bool run_until(boost::asio::io_context& io, Predicate done,
               std::chrono::steady_clock::duration hang_guard = std::chrono::seconds(10)) {
  const auto deadline = std::chrono::steady_clock::now() + hang_guard;
  while (!done() && std::chrono::steady_clock::now() < deadline)
    io.run_one_for(std::chrono::milliseconds(10));
  return done();
}

}  // namespace testbed::protocol
