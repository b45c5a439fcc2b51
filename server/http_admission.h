// Which connections the HTTP server takes, keeps and closes (issue 12.5): a pure policy
// of the time, the new connection's peer address and the connections already open, so
// that a test drives it on a fake clock; http_server.cpp carries its decisions out.
//
// The aim: E-STOP and the API answer however many slow or idle clients are connected.
// - Every phase of a connection has a deadline (phase_deadline): a request's header must
//   be whole within header_timeout of the connection's accept or of the request's first
//   byte, so a client that trickles its header holds a slot for seconds, not a minute.
// - One peer address holds at most max_per_peer connections; past that its own oldest
//   idle or reading connection makes room (a client's new connection wins over its stale
//   ones), and only if all of them are busy is it refused.
// - When the ordinary slots (max_connections − reserve) are taken, the oldest connection
//   that is not busy (idle, reading, or closing; ordinary before reserved, then overdue
//   ones first) is evicted for the new one, which takes its slot; busy connections (a
//   handler running, a response being written) are never evicted.
// - If every connection is busy, up to `reserve` more are admitted into the reserve: their
//   request is read, and only a reserved request (POST /api/estop) is served; any other is
//   answered 503. Past that the connection is refused (503, unread).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

namespace testbed::server {

using AdmissionClock = std::chrono::steady_clock;

// What an open connection is doing.
enum class ConnectionPhase : std::uint8_t {
  kReading,  // a request's header or body is arriving; a new connection starts here
  kIdle,     // keep-alive: waiting for the first byte of the next request
  kBusy,     // its request is being handled or its response written: never evicted
  kClosing,  // sent a closing response; draining what the client still sends
};
const char* to_string(ConnectionPhase p);

struct ConnectionView {
  std::uint64_t id = 0;
  std::string_view peer;  // the peer's IP address (no port)
  ConnectionPhase phase = ConnectionPhase::kReading;
  AdmissionClock::time_point since{};  // when this phase began (kReading: the accept, or
                                       // the first byte of this request)
  bool reserved = false;               // admitted into the reserve
};

struct AdmissionLimits {
  std::size_t max_connections = 256;  // open at once, reserve included; > reserve
  std::size_t max_per_peer = 64;      // open at once from one IP address; > 0
  std::size_t reserve = 16;           // of max_connections: admitted only when every other
                                      // connection is busy, for reserved requests only
  std::chrono::milliseconds header_timeout{5000};  // a request's header, whole [> 0]
  std::chrono::milliseconds idle_timeout{60000};   // keep-alive wait, a body, a write
  std::chrono::milliseconds linger{2000};          // draining after a closing response
};

struct Admission {
  enum class Verdict : std::uint8_t { kAccept, kRefuse };
  Verdict verdict = Verdict::kRefuse;
  std::optional<std::uint64_t> evict;  // close this connection first, the new one takes its slot
  bool reserved = false;               // accepted into the reserve
  const char* reason = "";             // a refusal's: "peer_limit" or "full"
  bool accepted() const { return verdict == Verdict::kAccept; }
};

// The decision for a new connection from `peer` at `now`, given every open connection.
Admission admit(const AdmissionLimits& limits, AdmissionClock::time_point now,
                std::string_view peer, std::span<const ConnectionView> open);

// When a connection that entered `phase` at `since` is closed if the phase has not ended
// (kBusy: each write is bounded by idle_timeout instead; this returns since + idle_timeout).
AdmissionClock::time_point phase_deadline(const AdmissionLimits& limits, ConnectionPhase phase,
                                          AdmissionClock::time_point since);

}  // namespace testbed::server
