// The browser's live feed (cf. Beast chat-multi's shared_state fan-out): on the io thread,
// a snapshot of every robot at `rate_hz` on absolute deadlines, the hub's events as they
// happen, and a hello for each new client (the current experiment and the last seconds of
// snapshots, so a page that reconnects can refill its plots). Every message is serialized
// once and the same shared_ptr<const std::string> goes to every client; clients sit behind
// TelemetrySink (a WebSocket session, or a fake in tests) and each queues on its own, so a
// slow one slows nobody else. The message shapes are in docs/api.md ("WebSocket /ws").
//
// It also measures itself (GET /api/telemetry): how long a robot's STATE waits from its
// arrival at the server until a snapshot holding it has been handed to every client, and
// how long a tick takes, in wall and in CPU time. Telemetry knows nothing of the hub: right after
// the snapshot it asks an optional StateArrivals callback for the arrival times of the states that
// snapshot holds (Hub::state_arrivals), and reads the monotonic clock before building and
// after handing the snapshot over. SnapshotLatency (times passed in: no clock, no IO)
// counts each state once, in the first snapshot built after it arrived, and keeps the
// latencies in fixed rings. Everything runs on the io thread, so a state that arrived
// before a snapshot was built is in it, and one that arrived after is not.
#pragma once

#include <algorithm>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "server/send_queue.h"

namespace testbed::server {

// One client of the feed. Every call is made on the io thread.
struct TelemetrySink {
  virtual ~TelemetrySink() = default;
  // Queues `message` for the client; `is_event` messages (events, hello) must never be
  // dropped, snapshots may be when the client is slow.
  virtual void send(SharedMessage message, bool is_event) = 0;
  // Snapshots this client has dropped so far (it was slow).
  virtual std::uint64_t dropped() const { return 0; }
  // Ends the client (Telemetry::stop()); it may call Telemetry::remove meanwhile.
  virtual void close() {}
};

class Router;  // server/http_server.h

// Percentiles of the values a LatencyRing holds, and how many it was given in all.
struct LatencySummary {
  double p50 = 0, p99 = 0, max = 0, mean = 0;  // over the values held [µs]; 0 without any
  std::uint64_t count = 0;                     // values recorded since the start, held or not
};

// The last `capacity` latencies in a ring allocated once: the newest overwrites the oldest,
// so the memory never grows. No clock, no IO.
class LatencyRing {
 public:
  explicit LatencyRing(std::size_t capacity);  // capacity >= 1, else std::invalid_argument
  void add(double us);                         // a latency [µs]
  std::size_t size() const {                   // values held, <= capacity
    return static_cast<std::size_t>(std::min<std::uint64_t>(count_, values_.size()));
  }
  std::size_t capacity() const { return values_.size(); }
  std::uint64_t count() const { return count_; }
  // Nearest-rank percentiles of the values held (p_k is the smallest value with at least
  // k % of them at or below it); O(size), a copy of the values.
  LatencySummary summary() const;

 private:
  std::vector<double> values_;
  std::uint64_t count_ = 0;  // the next value goes to values_[count_ % capacity]
};

// The bookkeeping of the feed's latencies, with every time passed in (monotonic clock,
// protocol::monotonic_ns) so that tests run without a clock.
class SnapshotLatency {
 public:
  // Keeps the last `state_capacity` state latencies (5 s of 100 robots at 20 Hz) and the
  // last `tick_capacity` ticks (10 s at 20 Hz); both >= 1.
  explicit SnapshotLatency(std::size_t state_capacity = 10'000, std::size_t tick_capacity = 200);
  // A snapshot built at `built_ns` holds the latest states of the robots, which arrived at
  // `arrivals_ns`; it was handed to every client (queued or written to its socket) at
  // `sent_ns`. A state that arrived after the previous recorded snapshot was built enters
  // a snapshot for the first time and adds sent_ns - arrival; an older one, already sent,
  // adds nothing. The tick's own time, sent_ns - built_ns, goes to tick().
  // Precondition: built_ns <= sent_ns, and built_ns not before the previous call's.
  void record(std::int64_t built_ns, std::span<const std::int64_t> arrivals_ns,
              std::int64_t sent_ns);
  LatencySummary state_to_snapshot() const { return states_.summary(); }  // [µs]
  LatencySummary tick() const { return ticks_.summary(); }                // [µs]
  std::size_t states_held() const { return states_.size(); }

 private:
  LatencyRing states_, ticks_;
  std::int64_t last_built_ns_ = std::numeric_limits<std::int64_t>::min();  // none yet
};

struct TelemetryConfig {
  double rate_hz = 20;            // snapshots per second, [1, 100]
  double history_s = 10;          // how far back hello's history reaches [s], (0, 60]
  std::size_t history_max = 200;  // at most this many snapshots in it, >= 1; at higher
                                  // rates the history keeps every k-th snapshot
  std::size_t max_clients = 64;   // registered clients, >= 1; more are refused
  void validate() const;          // throws std::invalid_argument naming the field
};

class Telemetry : public std::enable_shared_from_this<Telemetry> {
 public:
  // The {"type": "snapshot", ...} message of this instant (Hub::snapshot).
  using SnapshotSource = std::function<nlohmann::json()>;
  // The current experiment as GET /api/experiments/N shows it, or null (Hub::current_experiment).
  using ExperimentSource = std::function<nlohmann::json()>;
  // Appends to `arrivals_ns` the arrival times (protocol::monotonic_ns) of the latest STATE
  // of every robot in the snapshot just taken (Hub::state_arrivals); called right after
  // SnapshotSource, in the same tick.
  using StateArrivals = std::function<void(std::vector<std::int64_t>& arrivals_ns)>;

  // Throws std::invalid_argument for a bad config. Own it by shared_ptr (start() needs it).
  Telemetry(boost::asio::io_context& io, TelemetryConfig config, SnapshotSource snapshot,
            ExperimentSource experiment);
  Telemetry(const Telemetry&) = delete;
  Telemetry& operator=(const Telemetry&) = delete;

  // A snapshot now, then one per period on deadlines start + k/rate (missed ones skipped).
  void start();
  // Cancels the timer and closes every client; later add() calls are refused.
  void stop();
  // One snapshot now: serialized once, kept in the history, sent to every client; then its
  // latencies are recorded (latency()).
  void tick();
  // `event` ({"type": "event", ...}): serialized once, sent to every client, never dropped.
  void publish_event(const nlohmann::json& event);

  // Registers `sink` weakly (it is not kept alive) and queues hello to it at once; false,
  // and nothing sent, when max_clients are registered or after stop().
  bool add(const std::shared_ptr<TelemetrySink>& sink);
  void remove(const TelemetrySink* sink);  // also fine for a sink never added
  bool full() const;                       // add() would be refused
  std::size_t clients() const;             // registered and alive

  // The hello a client connecting now gets: {"type": "hello", "rate_hz", "experiment",
  // "history": [snapshots, oldest first]}. Built once per tick and shared.
  SharedMessage hello();

  struct Stats {
    std::uint64_t snapshots = 0;  // snapshots serialized
    std::uint64_t events = 0;     // events serialized
    std::uint64_t hellos = 0;     // hellos serialized (a tick's clients share one)
    std::uint64_t dropped = 0;    // snapshots dropped by the clients registered now
    std::size_t clients = 0;
  };
  Stats stats() const;
  const TelemetryConfig& config() const { return cfg_; }

  // Without it (the default) no state-to-snapshot latency is recorded, only the ticks'.
  void set_state_arrivals(StateArrivals arrivals) { state_arrivals_ = std::move(arrivals); }
  const SnapshotLatency& latency() const { return latency_; }
  // The io thread's CPU time in each of the last 200 ticks [µs] (CLOCK_THREAD_CPUTIME_ID):
  // what a tick costs without the time the thread waited for a core.
  LatencySummary tick_cpu() const { return tick_cpu_.summary(); }

 private:
  void schedule();
  void broadcast(const SharedMessage& message, bool is_event);
  void prune();

  TelemetryConfig cfg_;
  SnapshotSource snapshot_;
  ExperimentSource experiment_;
  boost::asio::steady_timer timer_;
  std::chrono::steady_clock::time_point start_{};
  std::chrono::nanoseconds period_;
  std::vector<std::weak_ptr<TelemetrySink>> sinks_;
  std::deque<SharedMessage> history_;  // oldest first
  std::size_t history_capacity_ = 0, history_stride_ = 1;
  SharedMessage hello_;  // cached until the next tick or event
  Stats stats_;
  bool stopped_ = false;
  StateArrivals state_arrivals_;
  std::vector<std::int64_t> arrivals_;  // the current tick's, reused
  SnapshotLatency latency_;
  LatencyRing tick_cpu_{200};
};

// JSON text for the feed: invalid UTF-8 (a robot name, say) is replaced, never thrown.
std::string dump_message(const nlohmann::json& message);

// The body of GET /api/telemetry (docs/api.md): {"rate_hz", "clients", "snapshots",
// "events", "hellos", "dropped", "state_to_snapshot_us" and "tick_us": {"p50", "p99",
// "max", "mean", "count"}, and "tick_cpu_us" likewise}.
nlohmann::json telemetry_report(const Telemetry& telemetry);

// Adds GET /api/telemetry and installs `arrivals` as telemetry's StateArrivals (in
// testbed-server, the hub's). Holds telemetry weakly: 503 once it is gone.
void add_telemetry_routes(Router& router, const std::shared_ptr<Telemetry>& telemetry,
                          Telemetry::StateArrivals arrivals);

}  // namespace testbed::server
