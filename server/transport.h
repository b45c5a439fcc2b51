// Where the server's core sends datagrams: the UDP socket (UdpEndpoint) in testbed-server,
// a recording fake in the tests. The core decides what to send and to whom; this sends it.
#pragma once

#include <boost/asio/ip/udp.hpp>
#include <cstdint>

#include "protocol/messages.h"

namespace testbed::server {

class Transport {
 public:
  virtual ~Transport() = default;
  // Encodes `msg` with the server's sender id and the next sequence number, sends it
  // without blocking (a datagram that cannot be sent is dropped and counted), and
  // returns that sequence number.
  virtual std::uint32_t send(const boost::asio::ip::udp::endpoint& to,
                             const protocol::Message& msg) = 0;
};

}  // namespace testbed::server
