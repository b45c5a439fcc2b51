// One side's datagrams, socket-agnostic: what it sends numbered, encoded and sealed (signed
// with the lab key, or left unsigned without one), what it receives opened (verified
// against the key and the replay window, or refused when signed and this side has none)
// and counted by result. The server's UDP endpoint, the robot daemon and testbed-estop
// each put one between their socket and the protocol; no IO, every clock passed in.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "protocol/auth.h"
#include "protocol/messages.h"

namespace testbed::protocol {

class SealedChannel {
 public:
  // `key`: the lab key (--key), or none: sends unsigned and drops signed datagrams.
  explicit SealedChannel(std::optional<AuthKey> key, ReplayConfig replay = {});
  SealedChannel(const SealedChannel&) = delete;
  SealedChannel& operator=(const SealedChannel&) = delete;

  bool has_key() const { return auth_.has_key(); }
  // Received datagrams by AuthResult.
  AuthCounts counts() const { return auth_.counts(); }

  struct Sealed {
    std::span<const std::uint8_t> bytes;  // the datagram to send, in the caller's buffer;
                                          // empty when it does not fit
    std::uint32_t seq = 0;                // its header's sequence number
  };
  // Encodes `msg` into `buf` with a header from `sender`, the next sequence number (1, 2,
  // ...; taken even when the datagram does not fit) and send_time_ns = now_mono_ns, then
  // seals it at `now_wall_ns` (the sender's wall clock [ns since 1970]). One caller at a
  // time: numbering is not atomic (a caller on two threads numbers and sends under one
  // lock, so that the datagrams leave in the order of their numbers). Never allocates.
  Sealed seal(std::uint32_t sender, const Message& msg, std::span<std::uint8_t> buf,
              std::int64_t now_mono_ns, std::int64_t now_wall_ns);
  // As seal(), numbered `seq` by the caller (the server's core numbers its own datagrams,
  // server/outputs.h); this channel's own numbering is left as it is.
  Sealed seal_numbered(std::uint32_t sender, std::uint32_t seq, const Message& msg,
                       std::span<std::uint8_t> buf, std::int64_t now_mono_ns,
                       std::int64_t now_wall_ns);

  struct Opened {
    AuthResult result = AuthResult::kMalformed;
    std::span<const std::uint8_t> payload;  // header and body, for decode(); empty unless ok()
    // The first datagram dropped as kNoKey, or the first as kUnsigned: a key mismatch
    // between this side and a peer, worth saying once (the counts hold the rest).
    bool first_mismatch = false;
    bool ok() const { return result == AuthResult::kOk; }
  };
  // Verifies a received datagram at `now_wall_ns` (this side's wall clock) and counts its
  // result. One thread.
  Opened open(std::span<const std::uint8_t> datagram, std::int64_t now_wall_ns);

 private:
  DatagramAuth auth_;
  std::uint32_t seq_ = 0;
  bool told_unsigned_ = false, told_no_key_ = false;
};

}  // namespace testbed::protocol
