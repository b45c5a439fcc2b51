// Is a daemon's old socket still open? The server asks before it gives a robot's name to a
// HELLO with another secret (robot_registry.h, OldDaemon). It sends one empty datagram to
// the endpoint from a socket connected to it: where nothing is bound any more, the host
// answers ICMP port unreachable, which the socket reports as ECONNREFUSED (kGone). No
// such answer within the timeout (kAlive): a socket is still bound there, the process
// alive, stopped or stalled, or the answer was lost or filtered. An empty datagram is
// harmless to a daemon that reads it: it drops it as malformed and counts it.
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <functional>
#include <memory>

#include "server/robot_registry.h"

namespace testbed::server {

// On loopback the answer takes microseconds; on a LAN one round trip.
inline constexpr std::chrono::milliseconds kProbeTimeout{250};

class EndpointProbe : public std::enable_shared_from_this<EndpointProbe> {
 public:
  using Done = std::function<void(OldDaemon)>;  // kGone or kAlive, once, on the io thread
  static std::shared_ptr<EndpointProbe> start(boost::asio::io_context& io,
                                              const boost::asio::ip::udp::endpoint& to,
                                              Done done,
                                              std::chrono::milliseconds timeout = kProbeTimeout);
  // Never calls done.
  void cancel();

  explicit EndpointProbe(boost::asio::io_context& io) : socket_(io), timer_(io) {}

 private:
  void run(const boost::asio::ip::udp::endpoint& to, std::chrono::milliseconds timeout);
  void finish(OldDaemon verdict);

  boost::asio::ip::udp::socket socket_;
  boost::asio::steady_timer timer_;
  char byte_ = 0;
  Done done_;
};

}  // namespace testbed::server
