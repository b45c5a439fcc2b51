#include "protocol/sealed_channel.h"

#include <utility>

namespace testbed::protocol {
namespace {

DatagramAuth make_auth(std::optional<AuthKey> key, ReplayConfig replay) {
  if (key) return DatagramAuth(std::move(*key), replay);
  return DatagramAuth();
}

}  // namespace

SealedChannel::SealedChannel(std::optional<AuthKey> key, ReplayConfig replay)
    : auth_(make_auth(std::move(key), replay)) {}

SealedChannel::Sealed SealedChannel::seal(std::uint32_t sender, const Message& msg,
                                          std::span<std::uint8_t> buf, std::int64_t now_mono_ns,
                                          std::int64_t now_wall_ns) {
  return seal_numbered(sender, ++seq_, msg, buf, now_mono_ns, now_wall_ns);
}

SealedChannel::Sealed SealedChannel::seal_numbered(std::uint32_t sender, std::uint32_t seq,
                                                   const Message& msg, std::span<std::uint8_t> buf,
                                                   std::int64_t now_mono_ns,
                                                   std::int64_t now_wall_ns) {
  Header h;
  h.sender = sender;
  h.seq = seq;
  h.send_time_ns = now_mono_ns;
  const std::size_t n = auth_.seal(buf, encode(h, msg, buf), now_wall_ns);
  return {buf.first(n), h.seq};
}

SealedChannel::Opened SealedChannel::open(std::span<const std::uint8_t> datagram,
                                          std::int64_t now_wall_ns) {
  const Verdict v = auth_.open(datagram, now_wall_ns);
  Opened o{v.result, datagram.first(v.payload_size), false};
  if (v.result == AuthResult::kNoKey) o.first_mismatch = !std::exchange(told_no_key_, true);
  if (v.result == AuthResult::kUnsigned) o.first_mismatch = !std::exchange(told_unsigned_, true);
  return o;
}

}  // namespace testbed::protocol
