// The server's UDP socket: receives datagrams and hands them to one handler; sends
// without ever blocking (a full socket buffer drops the datagram and counts it).
#pragma once

#include <array>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <cstdint>
#include <functional>
#include <span>

#include "protocol/messages.h"

namespace testbed::server {

class UdpEndpoint {
 public:
  using Handler = std::function<void(const boost::asio::ip::udp::endpoint& from,
                                     std::span<const std::uint8_t> datagram, std::int64_t now_ns)>;
  UdpEndpoint(boost::asio::io_context& io, const boost::asio::ip::udp::endpoint& bind, Handler h);
  void start();
  void close();
  // Encodes with the server's sender id and the next sequence number; returns that seq.
  std::uint32_t send(const boost::asio::ip::udp::endpoint& to, const protocol::Message& msg);
  std::uint16_t port() const { return port_; }
  std::uint64_t sent() const { return sent_; }
  std::uint64_t send_failures() const { return send_failures_; }

 private:
  void receive();
  boost::asio::ip::udp::socket socket_;
  Handler handler_;
  std::array<std::uint8_t, 2048> rx_{};
  boost::asio::ip::udp::endpoint from_;
  std::uint32_t seq_ = 0;
  std::uint16_t port_ = 0;
  std::uint64_t sent_ = 0, send_failures_ = 0;
};

}  // namespace testbed::server
