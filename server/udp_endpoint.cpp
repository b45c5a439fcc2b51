#include "server/udp_endpoint.h"

#include <sys/socket.h>

#include <cstdio>

#include "protocol/clock.h"
#include "server/bind_error.h"

namespace testbed::server {

namespace asio = boost::asio;
using asio::ip::udp;

UdpEndpoint::UdpEndpoint(asio::io_context& io, const udp::endpoint& bind, Handler h,
                         UdpAuthConfig auth)
    : socket_(io),
      handler_(std::move(h)),
      channel_(std::move(auth.key), auth.replay),
      wall_clock_(std::move(auth.wall_clock)),
      verbose_(auth.verbose) {
  socket_.open(bind.protocol());
  boost::system::error_code ec;
  if (socket_.bind(bind, ec))  // e.g. another server on this port
    throw BindError("UDP", "--udp-port", bind.address().to_string(), bind.port(), ec);
  socket_.non_blocking(true);
  // Room for the datagrams of every robot while the io thread is busy elsewhere for a
  // moment: the default (208 KiB) holds a few hundred. SO_RCVBUFFORCE passes
  // net.core.rmem_max where the process may (CAP_NET_ADMIN); SO_RCVBUF is capped by it.
  const int fd = socket_.native_handle();
  const int want = kReceiveBuffer;
  if (::setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &want, sizeof want) != 0)
    ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &want, sizeof want);
  socklen_t len = sizeof receive_buffer_;
  ::getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &receive_buffer_, &len);
  receive_buffer_ /= 2;  // the kernel reports twice the size asked, for its bookkeeping
  port_ = socket_.local_endpoint().port();
}

void UdpEndpoint::start() { receive(); }

void UdpEndpoint::close() {
  boost::system::error_code ec;
  socket_.close(ec);
}

void UdpEndpoint::receive() {
  socket_.async_receive_from(asio::buffer(rx_), from_,
                             [this](const boost::system::error_code& ec, std::size_t n) {
                               if (ec == asio::error::operation_aborted || !socket_.is_open())
                                 return;
                               if (!ec) on_receive(n);
                               receive();
                             });
}

void UdpEndpoint::on_receive(std::size_t n) {
  const std::int64_t now = protocol::monotonic_ns();
  const protocol::SealedChannel::Opened v = channel_.open({rx_.data(), n}, wall_clock_());
  if (v.ok()) return handler_(from_, v.payload, now);
  // A key mismatch between the server and a daemon looks like a daemon that never joins:
  // say it once.
  if (!v.first_mismatch || !verbose_) return;
  auto peer = [&] { return from_.address().to_string() + ":" + std::to_string(from_.port()); };
  if (v.result == protocol::AuthResult::kNoKey) {
    std::fprintf(stderr,
                 "testbed-server: a signed datagram from %s dropped: this server has no --key "
                 "(every signed one is dropped and counted as no_key)\n",
                 peer().c_str());
  }
  if (v.result == protocol::AuthResult::kUnsigned) {
    std::fprintf(stderr,
                 "testbed-server: an unsigned datagram from %s dropped: this server has a --key "
                 "and the sender none (every unsigned one is dropped and counted as unsigned)\n",
                 peer().c_str());
  }
}

void UdpEndpoint::send(const Outgoing& d) {
  std::array<std::uint8_t, protocol::kMaxDatagram> buf{};
  const std::span<const std::uint8_t> bytes =
      channel_
          .seal_numbered(protocol::kServerId, d.seq, d.msg, buf, protocol::monotonic_ns(),
                         wall_clock_())
          .bytes;
  boost::system::error_code ec;
  if (!bytes.empty()) socket_.send_to(asio::buffer(bytes.data(), bytes.size()), d.to, 0, ec);
  if (bytes.empty() || ec)
    ++send_failures_;
  else
    ++sent_;
}

}  // namespace testbed::server
