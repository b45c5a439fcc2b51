// What the server's experiment core (server/experiment_controller.h) decides to emit, as a
// value: its handlers return it and the Hub (server/hub.*) flushes it to the UDP socket
// and the event hook. The core numbers its datagrams itself (1, 2, 3 ... per server
// process, every kind of datagram in one sequence, a resend under a new number), so the
// socket seals each with the number it is given (protocol::SealedChannel::seal_numbered).
#pragma once

#include <boost/asio/ip/udp.hpp>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <vector>

#include "protocol/messages.h"

namespace testbed::server {

// A datagram to send: `msg` to `to`, its header numbered `seq`.
struct Outgoing {
  boost::asio::ip::udp::endpoint to;
  protocol::Message msg;
  std::uint32_t seq = 0;
};

// A HELLO with another secret than its name's: the Hub probes the old daemon's endpoint
// (server/endpoint_probe.h) and hands the verdict to on_probe_result.
struct ProbeRequest {
  protocol::Hello hello;
  boost::asio::ip::udp::endpoint from, old;
  std::uint32_t seq = 0;
};

struct [[nodiscard]] Outputs {
  std::vector<Outgoing> datagrams;  // in the order of their seqs, to be sent in that order
  // {"type": "event", "t_wall", "experiment", "status", "t", "agent", "kind", "detail"}
  // (docs/api.md), in the order they happened.
  std::vector<nlohmann::json> events;
  std::optional<ProbeRequest> probe;  // an endpoint to probe (on_datagram only)
  bool empty() const { return datagrams.empty() && events.empty() && !probe; }
};

}  // namespace testbed::server
