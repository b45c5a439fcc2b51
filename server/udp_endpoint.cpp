#include "server/udp_endpoint.h"

#include "protocol/clock.h"

namespace testbed::server {

namespace asio = boost::asio;
using asio::ip::udp;

UdpEndpoint::UdpEndpoint(asio::io_context& io, const udp::endpoint& bind, Handler h)
    : socket_(io), handler_(std::move(h)) {
  socket_.open(bind.protocol());
  socket_.bind(bind);  // throws system_error (e.g. address in use), reported by main
  socket_.non_blocking(true);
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
                               if (ec == asio::error::operation_aborted || !socket_.is_open()) return;
                               if (!ec) handler_(from_, {rx_.data(), n}, protocol::monotonic_ns());
                               receive();
                             });
}

std::uint32_t UdpEndpoint::send(const udp::endpoint& to, const protocol::Message& msg) {
  std::array<std::uint8_t, protocol::kMaxDatagram> buf{};
  protocol::Header h;
  h.sender = protocol::kServerId;
  h.seq = ++seq_;
  h.send_time_ns = protocol::monotonic_ns();
  const std::size_t n = protocol::encode(h, msg, buf);
  boost::system::error_code ec;
  if (n) socket_.send_to(asio::buffer(buf.data(), n), to, 0, ec);
  if (!n || ec) ++send_failures_;
  else ++sent_;
  return h.seq;
}

}  // namespace testbed::server
