#include "tests/tools/netem/netem_proxy.h"

#include <chrono>
#include <stdexcept>

namespace testbed::netem {

namespace asio = boost::asio;
using asio::ip::udp;
using nlohmann::json;

namespace {

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

json to_json(const DirectionStats& s, std::uint64_t send_errors) {
  return {{"in", s.in},
          {"out", s.out},
          {"dropped", s.dropped()},
          {"lost", s.lost},
          {"outage", s.outage},
          {"duplicated", s.duplicated},
          {"reordered", s.reordered},
          {"send_errors", send_errors}};
}

}  // namespace

void ProxyConfig::validate() const {
  if (!listen.address().is_loopback())
    throw std::invalid_argument("--listen " + listen.address().to_string() +
                                ": loopback addresses only");
  if (!server.address().is_loopback())
    throw std::invalid_argument("--server " + server.address().to_string() +
                                ": loopback addresses only");
  if (server.port() == 0) throw std::invalid_argument("--server: the port must not be 0");
  up.validate();
  down.validate();
}

NetemProxy::NetemProxy(asio::io_context& io, ProxyConfig cfg)
    : io_(io),
      cfg_(std::move(cfg)),
      listen_(io),
      timer_(io),
      up_(cfg_.up, cfg_.seed * 2 + 1),
      down_(cfg_.down, cfg_.seed * 2 + 2) {
  cfg_.validate();
  t0_ns_ = steady_ns();
  for (const Outage& o : cfg_.up_outages) up_.add_outage(o);
  for (const Outage& o : cfg_.down_outages) down_.add_outage(o);
  listen_.open(cfg_.listen.protocol());
  listen_.bind(cfg_.listen);  // throws system_error (address in use), reported by main
  listen_.non_blocking(true);
  port_ = listen_.local_endpoint().port();
}

double NetemProxy::now() const { return static_cast<double>(steady_ns() - t0_ns_) * 1e-9; }

void NetemProxy::start() {
  open_ = true;
  receive_daemons();
}

void NetemProxy::stop() {
  open_ = false;
  boost::system::error_code ec;
  timer_.cancel();
  listen_.close(ec);
  for (auto& [ep, p] : peers_) p->socket.close(ec);
}

void NetemProxy::outage_now(double duration, bool up, bool down) {
  const Outage o{now(), duration};
  if (up) up_.add_outage(o);
  if (down) down_.add_outage(o);
}

json NetemProxy::stats() const {
  return {{"t", now()},
          {"peers", peers_.size()},
          {"queued", queue_.size()},
          {"up", to_json(up_.stats(), send_errors_up_)},
          {"down", to_json(down_.stats(), send_errors_down_)}};
}

void NetemProxy::receive_daemons() {
  listen_.async_receive_from(asio::buffer(rx_), rx_from_,
                             [this](const boost::system::error_code& ec, std::size_t n) {
                               if (!open_ || ec == asio::error::operation_aborted) return;
                               if (!ec && rx_from_.address().is_loopback())
                                 forward(Direction::kUp, peer_for(rx_from_), rx_.data(), n);
                               receive_daemons();
                             });
}

std::shared_ptr<NetemProxy::Peer> NetemProxy::peer_for(const udp::endpoint& daemon) {
  auto it = peers_.find(daemon);
  if (it != peers_.end()) return it->second;
  auto p = std::make_shared<Peer>(io_);
  p->daemon = daemon;
  p->socket.open(cfg_.server.protocol());
  p->socket.bind(udp::endpoint(cfg_.server.address(), 0));
  p->socket.non_blocking(true);
  peers_.emplace(daemon, p);
  receive_server(p);
  return p;
}

void NetemProxy::receive_server(const std::shared_ptr<Peer>& peer) {
  peer->socket.async_receive_from(asio::buffer(peer->rx), peer->rx_from,
                                  [this, peer](const boost::system::error_code& ec, std::size_t n) {
                                    if (!open_ || ec == asio::error::operation_aborted) return;
                                    if (!ec && peer->rx_from == cfg_.server)
                                      forward(Direction::kDown, peer, peer->rx.data(), n);
                                    receive_server(peer);
                                  });
}

void NetemProxy::forward(Direction dir, const std::shared_ptr<Peer>& peer, const std::uint8_t* data,
                         std::size_t n) {
  const std::int64_t now_ns = steady_ns();
  const double t = static_cast<double>(now_ns - t0_ns_) * 1e-9;
  const Fate f = (dir == Direction::kUp ? up_ : down_).decide(t);
  for (int i = 0; i < f.copies; ++i) {
    Copy c;
    c.due_ns = now_ns + static_cast<std::int64_t>(f.delay[i] * 1e9);
    c.order = ++order_;
    c.dir = dir;
    c.peer = peer;
    c.bytes.assign(data, data + n);
    if (f.delay[i] == 0) {
      send(c);  // no delay: at once (it may overtake copies that wait)
    } else {
      queue_.push(std::move(c));
    }
  }
  arm();
}

void NetemProxy::send(const Copy& c) {
  boost::system::error_code ec;
  if (c.dir == Direction::kUp) {
    c.peer->socket.send_to(asio::buffer(c.bytes), cfg_.server, 0, ec);
    if (ec) ++send_errors_up_;
  } else {
    listen_.send_to(asio::buffer(c.bytes), c.peer->daemon, 0, ec);
    if (ec) ++send_errors_down_;
  }
}

void NetemProxy::arm() {
  if (queue_.empty() || !open_) return;
  const std::int64_t due = queue_.top().due_ns;
  if (armed_ns_ >= 0 && armed_ns_ <= due) return;  // already waiting for an earlier one
  armed_ns_ = due;
  timer_.expires_at(asio::steady_timer::time_point(std::chrono::nanoseconds(due)));
  timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec == asio::error::operation_aborted) return;  // re-armed for an earlier copy
    armed_ns_ = -1;
    on_timer();
  });
}

void NetemProxy::on_timer() {
  if (!open_) return;
  const std::int64_t now_ns = steady_ns();
  while (!queue_.empty() && queue_.top().due_ns <= now_ns) {
    send(queue_.top());
    queue_.pop();
  }
  arm();
}

}  // namespace testbed::netem
