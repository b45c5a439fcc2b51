// The browser's live feed (cf. Beast chat-multi's shared_state fan-out): on the io thread,
// a snapshot of every robot at `rate_hz` on absolute deadlines, the hub's events as they
// happen, and a hello for each new client (the current experiment and the last seconds of
// snapshots, so a page that reconnects can refill its plots). Every message is serialized
// once and the same shared_ptr<const std::string> goes to every client; clients sit behind
// TelemetrySink (a WebSocket session, or a fake in tests) and each queues on its own, so a
// slow one slows nobody else. The message shapes are in docs/api.md ("WebSocket /ws").
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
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

  // Throws std::invalid_argument for a bad config. Own it by shared_ptr (start() needs it).
  Telemetry(boost::asio::io_context& io, TelemetryConfig config, SnapshotSource snapshot,
            ExperimentSource experiment);
  Telemetry(const Telemetry&) = delete;
  Telemetry& operator=(const Telemetry&) = delete;

  // A snapshot now, then one per period on deadlines start + k/rate (missed ones skipped).
  void start();
  // Cancels the timer and closes every client; later add() calls are refused.
  void stop();
  // One snapshot now: serialized once, kept in the history, sent to every client.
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
};

// JSON text for the feed: invalid UTF-8 (a robot name, say) is replaced, never thrown.
std::string dump_message(const nlohmann::json& message);

}  // namespace testbed::server
