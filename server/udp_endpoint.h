// The server's UDP socket: receives datagrams and hands them to one handler; sends
// without ever blocking (a full socket buffer drops the datagram and counts it), each
// numbered as the server's core numbered it (server/outputs.h). With a
// key it signs every datagram it sends and verifies every one it receives: a datagram
// that fails (protocol/auth.h) is dropped and counted here and never reaches the handler.
#pragma once

#include <array>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>

#include "protocol/auth.h"
#include "protocol/messages.h"
#include "protocol/sealed_channel.h"
#include "server/outputs.h"

namespace testbed::server {

struct UdpAuthConfig {
  std::optional<protocol::AuthKey> key;  // none: sends unsigned, drops signed datagrams
  protocol::ReplayConfig replay = {};
  std::function<std::int64_t()> wall_clock = protocol::wall_ns;  // [ns since 1970]
  bool verbose = true;  // says once on stderr when datagrams are dropped for a key mismatch
};

class UdpEndpoint {
 public:
  // `datagram` is the header and body only (a signed datagram's trailer is cut off).
  using Handler = std::function<void(const boost::asio::ip::udp::endpoint& from,
                                     std::span<const std::uint8_t> datagram, std::int64_t now_ns)>;
  UdpEndpoint(boost::asio::io_context& io, const boost::asio::ip::udp::endpoint& bind, Handler h,
              UdpAuthConfig auth = {});
  void start();
  void close();
  // Encodes `d.msg` with the server's sender id and d.seq (the core's numbering), seals it
  // and sends it to d.to.
  void send(const Outgoing& d);
  std::uint16_t port() const { return port_; }
  // The socket's receive buffer as the kernel granted it [bytes] (kReceiveBuffer asked).
  int receive_buffer() const { return receive_buffer_; }
  static constexpr int kReceiveBuffer = 8 << 20;
  std::uint64_t sent() const { return sent_; }
  std::uint64_t send_failures() const { return send_failures_; }
  bool has_key() const { return channel_.has_key(); }
  protocol::AuthCounts auth_counts() const { return channel_.counts(); }

 private:
  void receive();
  void on_receive(std::size_t n);
  boost::asio::ip::udp::socket socket_;
  Handler handler_;
  protocol::SealedChannel channel_;
  std::function<std::int64_t()> wall_clock_;
  bool verbose_ = true;
  std::array<std::uint8_t, 2048> rx_{};
  boost::asio::ip::udp::endpoint from_;
  std::uint16_t port_ = 0;
  int receive_buffer_ = 0;
  std::uint64_t sent_ = 0, send_failures_ = 0;
};

}  // namespace testbed::server
