#include "server/endpoint_probe.h"

#include <boost/asio/post.hpp>

namespace testbed::server {

namespace asio = boost::asio;
using asio::ip::udp;

// done is always called from a handler, never from start() itself.
std::shared_ptr<EndpointProbe> EndpointProbe::start(asio::io_context& io, const udp::endpoint& to,
                                                    Done done, std::chrono::milliseconds timeout) {
  auto p = std::make_shared<EndpointProbe>(io);
  p->done_ = std::move(done);
  p->run(to, timeout);
  return p;
}

void EndpointProbe::run(const udp::endpoint& to, std::chrono::milliseconds timeout) {
  boost::system::error_code ec;
  socket_.open(to.protocol(), ec);
  if (!ec) socket_.connect(to, ec);
  if (!ec) socket_.send(asio::buffer(&byte_, 0), 0, ec);
  auto self = shared_from_this();
  if (ec) {  // refused at once: gone; any other error: cannot tell, the name stays where it is
    const OldDaemon v = ec == asio::error::connection_refused ? OldDaemon::kGone : OldDaemon::kAlive;
    asio::post(socket_.get_executor(), [self, v] { self->finish(v); });
    return;
  }
  socket_.async_receive(asio::buffer(&byte_, 1), [self](const boost::system::error_code& e, std::size_t) {
    if (e == asio::error::operation_aborted) return;
    self->finish(e == asio::error::connection_refused ? OldDaemon::kGone : OldDaemon::kAlive);
  });
  timer_.expires_after(timeout);
  timer_.async_wait([self](const boost::system::error_code& e) {
    if (!e) self->finish(OldDaemon::kAlive);
  });
}

void EndpointProbe::finish(OldDaemon verdict) {
  Done done = std::move(done_);
  done_ = nullptr;
  cancel();
  if (done) done(verdict);
}

void EndpointProbe::cancel() {
  done_ = nullptr;
  boost::system::error_code ec;
  timer_.cancel();
  socket_.close(ec);
}

}  // namespace testbed::server
