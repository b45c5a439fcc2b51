// Every robot daemon the server has heard from, with its link state.
#pragma once

#include <boost/asio/ip/udp.hpp>
#include <cstdint>
#include <array>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "control/robot_params.h"
#include "protocol/messages.h"

namespace testbed::server {

// A daemon that sends nothing for this long (wall time) is marked lost: it PINGs at 10 Hz,
// so this is three PINGs missed and a margin. With the hub's 50 ms housekeeping a killed
// daemon is marked lost within 0.4 s of its last datagram (docs/reliability.md, "Faults").
inline constexpr std::int64_t kLostAfterNs = 350'000'000;

// Round trips from an input (REFERENCE or LEADER_STATE) leaving the server to the first
// STATE that used it arriving back: the testbed's end-to-end control latency.
class InputLatency {
 public:
  void sent(std::uint32_t seq, std::int64_t ns);
  // A STATE that used input `seq` arrived at `ns`.
  void used(std::uint32_t seq, std::int64_t ns);
  std::size_t count() const { return n_; }
  // Percentile p in [0, 100] of the last kSamples round trips [µs]; 0 without samples.
  double percentile_us(double p) const;

 private:
  static constexpr std::size_t kSent = 512, kSamples = 4096;
  std::array<std::pair<std::uint32_t, std::int64_t>, kSent> sent_{};
  std::array<double, kSamples> samples_{};
  std::size_t n_ = 0;
  std::uint32_t last_used_ = 0;
};

struct RobotLink {
  std::uint32_t id = 0;                 // its sender id
  std::string name;
  protocol::Secret secret{};            // the daemon's secret (HELLO): who may use the name
  boost::asio::ip::udp::endpoint endpoint;
  protocol::PlantKind plant = protocol::PlantKind::kSim;
  control::RobotParams params;          // its own parameters (HELLO)
  bool connected = false;
  std::int64_t joined_ns = 0, last_seen_ns = 0;
  std::int64_t rtt_ns = 0, clock_offset_ns = 0;  // as the daemon measures them

  // Datagram sequence accounting (loss and gaps), since the daemon's last HELLO. `late`
  // counts datagrams older than the newest one (duplicates included), `duplicates` the
  // copies of one already received (within the last 64 seqs); `received` counts each
  // datagram once; `gaps` the seqs skipped and not (yet) received late: datagrams lost.
  std::uint32_t first_seq = 0, max_seq = 0;
  std::uint64_t received = 0, gaps = 0, late = 0, duplicates = 0;
  std::uint64_t window = 0;  // bit i: seq max_seq − i has been received
  std::uint64_t states = 0;

  InputLatency latency;
  std::optional<protocol::State> state;  // the newest STATE
  std::uint32_t state_seq = 0;
  std::int64_t state_arrival_ns = 0;  // when it arrived (protocol::monotonic_ns) [ns]

  double loss_percent() const;
  enum class Arrival { kNewest, kLate, kDuplicate };
  // Records a datagram's sequence number: the newest so far, older than one already seen
  // (reordered or delayed), or a copy of one already received.
  Arrival arrive(std::uint32_t seq);
  // arrive(seq) == kNewest.
  bool account(std::uint32_t seq) { return arrive(seq) == Arrival::kNewest; }
  void reset_sequence();
};

// Who may use a name (docs/protocol.md, "Who is a robot"). A name belongs to the daemon
// process that first said HELLO with it, known by the secret it drew at its start. A HELLO
// with that secret gets the name back from any endpoint, at any time. A HELLO with another
// secret (a restarted daemon, or another process) gets it only once the old daemon is
// proved gone: nothing is bound any more at its endpoint (EndpointProbe). While its socket
// is open (the process stopped, stalled or alive) the name stays its own.
enum class OldDaemon {
  kUnknown,  // not probed yet
  kAlive,    // something is still bound at the old endpoint (or the probe went unanswered)
  kGone,     // its port is closed: the old process is gone
};

class RobotRegistry {
 public:
  explicit RobotRegistry(std::size_t max_robots = 256) : max_(max_robots) {}
  enum class HelloResult {
    kNew,        // a name not seen before: a new link, this secret
    kBack,       // the same daemon (its secret), perhaps from a new endpoint
    kRestarted,  // another secret, the old daemon gone: the new process takes the old id
    kUnproven,   // another secret, `old` unknown: probe the old endpoint, then call again
    kNameInUse,  // another secret while the old daemon is alive
    kFull,
  };
  // A HELLO from `from`; `old` is what is known of the daemon that holds the name. Only
  // kNew, kBack and kRestarted change the registry (and set `link`).
  HelloResult hello(const protocol::Hello& h, const boost::asio::ip::udp::endpoint& from,
                    std::int64_t now_ns, RobotLink*& link, OldDaemon old = OldDaemon::kUnknown);
  RobotLink* by_id(std::uint32_t id);
  const RobotLink* by_id(std::uint32_t id) const;
  RobotLink* by_name(const std::string& name);
  const RobotLink* by_name(const std::string& name) const;
  // Marks links silent for kLostAfterNs as lost; returns the ones that just became lost.
  std::vector<RobotLink*> sweep(std::int64_t now_ns);
  std::vector<const RobotLink*> all() const;
  std::vector<RobotLink*> all();

 private:
  std::map<std::uint32_t, RobotLink> links_;
  std::uint32_t next_id_ = 1;
  std::size_t max_;
};

nlohmann::json to_json(const RobotLink& l, std::int64_t now_ns);

}  // namespace testbed::server
