// testbed-netem's proxy: one UDP socket where the robot daemons send (they are started
// with --server 127.0.0.1:LISTEN_PORT), and per daemon source endpoint one socket towards
// the server, so that the server sees distinct peers and its replies go back to the right
// daemon. Each direction has its own ImpairmentModel; delayed copies wait in a timer
// queue (one steady_timer at the earliest deadline), never in a sleep. Everything runs on
// one io_context thread.
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <cstdint>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <queue>
#include <vector>

#include "tests/tools/netem/impairment.h"

namespace testbed::netem {

enum class Direction { kUp, kDown };  // up: daemon → server; down: server → daemon

struct ProxyConfig {
  boost::asio::ip::udp::endpoint listen;  // for the daemons; loopback only (port 0: any free one)
  boost::asio::ip::udp::endpoint server;  // the server's UDP endpoint; loopback only
  Impairment up, down;
  std::vector<Outage> up_outages, down_outages;  // [s] since the proxy started
  std::uint64_t seed = 1;

  // Throws std::invalid_argument: a non-loopback address, a bad impairment.
  void validate() const;
};

class NetemProxy {
 public:
  NetemProxy(boost::asio::io_context& io, ProxyConfig cfg);
  void start();
  void stop();  // closes every socket; queued copies are not sent

  std::uint16_t port() const { return port_; }
  double now() const;  // seconds since the proxy was made (the outages' time)
  // An outage of `duration` seconds from now, in the directions given.
  void outage_now(double duration, bool up, bool down);
  // {"t", "peers", "queued", "up": {in, out, dropped, lost, outage, duplicated, reordered,
  //  send_errors}, "down": {...}}
  nlohmann::json stats() const;

 private:
  struct Peer {
    explicit Peer(boost::asio::io_context& io) : socket(io) {}
    boost::asio::ip::udp::socket socket;    // towards the server
    boost::asio::ip::udp::endpoint daemon;  // where the daemon sends from
    std::array<std::uint8_t, 2048> rx{};
    boost::asio::ip::udp::endpoint rx_from;
  };
  struct Copy {  // one copy of a datagram waiting to go out
    std::int64_t due_ns = 0;
    std::uint64_t order = 0;  // FIFO among equal deadlines
    Direction dir = Direction::kUp;
    std::shared_ptr<Peer> peer;
    std::vector<std::uint8_t> bytes;
  };
  struct Later {
    bool operator()(const Copy& a, const Copy& b) const {
      return a.due_ns != b.due_ns ? a.due_ns > b.due_ns : a.order > b.order;
    }
  };

  void receive_daemons();
  void receive_server(const std::shared_ptr<Peer>& peer);
  std::shared_ptr<Peer> peer_for(const boost::asio::ip::udp::endpoint& daemon);
  void forward(Direction dir, const std::shared_ptr<Peer>& peer, const std::uint8_t* data,
               std::size_t n);
  void send(const Copy& c);
  void arm();
  void on_timer();

  boost::asio::io_context& io_;
  ProxyConfig cfg_;
  boost::asio::ip::udp::socket listen_;
  boost::asio::steady_timer timer_;
  std::int64_t t0_ns_ = 0;
  std::int64_t armed_ns_ = -1;  // deadline the timer waits for; −1: none
  std::uint16_t port_ = 0;
  ImpairmentModel up_, down_;
  std::map<boost::asio::ip::udp::endpoint, std::shared_ptr<Peer>> peers_;
  std::priority_queue<Copy, std::vector<Copy>, Later> queue_;
  std::uint64_t order_ = 0;
  std::uint64_t send_errors_up_ = 0, send_errors_down_ = 0;
  std::array<std::uint8_t, 2048> rx_{};
  boost::asio::ip::udp::endpoint rx_from_;
  bool open_ = false;
};

}  // namespace testbed::netem
