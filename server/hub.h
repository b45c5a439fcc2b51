// The server's shared state (cf. Beast chat-multi's shared_state): it only wires. The
// experiment core (server/experiment_controller.h) decides and returns what to emit; the
// Hub flushes that to the UDP socket, the event log and hook, and the endpoint probes, and
// gives the core the store's writer as its Recorder, the clock, the housekeeping and
// stream timers, and the catalog insert of a new experiment off the io thread. Everything here runs
// on the one io_context thread; nothing blocks.
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/thread_pool.hpp>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "db/writer.h"
#include "server/endpoint_probe.h"
#include "server/experiment_controller.h"
#include "server/recorder.h"
#include "server/udp_endpoint.h"

namespace testbed::server {

struct HubConfig {
  boost::asio::ip::udp::endpoint udp;  // where daemons reach the server
  double time_scale = 1;               // experiment seconds per wall second
  std::size_t max_robots = 256;
  bool verbose = true;          // lifecycle lines on stderr
  db::Writer* store = nullptr;  // where experiments are recorded (none: not recorded)
  // A connection of its own for creating experiments, which assigns their ids (SQLite's
  // AUTOINCREMENT, one above every id ever used). The insert runs on `workers` when given
  // (else on the calling thread), never on the io thread: the store's busy timeout (5 s,
  // while the writer holds a long transaction) must not stall HELLO, PING and ACK.
  db::Store* catalog = nullptr;
  boost::asio::thread_pool* workers = nullptr;
  int first_experiment_id = 1;  // without a store
  UdpAuthConfig auth = {};      // the lab key (--key), or none: loopback only
};

class Hub {
 public:
  Hub(boost::asio::io_context& io, HubConfig config);
  void start();
  // Stops every running experiment (robots commanded to stop), waits briefly for their
  // ACKs, then calls done.
  void shutdown(std::function<void()> done);
  std::uint16_t udp_port() const { return udp_.port(); }
  int udp_receive_buffer() const { return udp_.receive_buffer(); }
  // Datagrams dropped so far: undecodable (protocol::decode), or not HELLO from an unknown sender.
  std::uint64_t rejected_datagrams() const { return core_.rejected_datagrams(); }
  // Datagrams received, by authentication result (protocol::AuthResult); those that were
  // not ok never reached the hub. GET /api/udp.
  protocol::AuthCounts auth_counts() const { return udp_.auth_counts(); }
  // {"key": bool, "sent", "send_failures", "rejected_datagrams", "auth": {"ok", ...}}.
  nlohmann::json udp_report() const;

  nlohmann::json robots() const;
  // Creates an experiment; `done` is called on the io thread (at once when nothing is to be
  // recorded or there are no workers) with kCreated {"id"} or why not.
  using Created = std::function<void(const CommandResult&)>;
  void create_experiment(const std::string& scenario_text, bool auto_start, Created done);
  void create_experiment(scenario::Scenario scenario, bool auto_start, const std::string& text,
                         Created done);
  // Whether the hub holds experiment `id` (the current server's experiments).
  bool has_experiment(int id) const { return core_.has_experiment(id); }
  CommandResult start_experiment(int id);
  CommandResult stop_experiment(int id);
  // E-STOPs every daemon (resent until each ACKs) and stops the active experiment;
  // {"estop": true, "robots": n}.
  CommandResult estop(const std::string& source = "http");
  CommandResult experiment(int id) const;
  nlohmann::json experiments() const;

  // For the telemetry feed (docs/api.md, "WebSocket /ws"), on the io thread:
  // {"type": "snapshot", "t_wall", "experiment", "robots": [...]}: every robot's latest
  // state, its leader and the point it follows.
  nlohmann::json snapshot() const;
  // Appends the arrival time (protocol::monotonic_ns) of the latest STATE of every robot
  // that snapshot() shows with one (Telemetry::StateArrivals).
  void state_arrivals(std::vector<std::int64_t>& arrivals_ns) const {
    core_.state_arrivals(arrivals_ns);
  }
  // The current experiment (the running one, else the newest created, else the one that
  // ended last) as experiment(id) gives it, or null.
  nlohmann::json current_experiment() const;
  // Called with every event the hub logs, as {"type": "event", ...}; on the io thread.
  void on_event(std::function<void(const nlohmann::json&)> hook) { event_hook_ = std::move(hook); }

 private:
  // Sends the core's datagrams (in the order of their seqs), then tells its events, then
  // starts its probe; then arms the stream timer at the core's next deadline.
  void flush(Outputs out);
  void on_datagram(const boost::asio::ip::udp::endpoint& from, std::span<const std::uint8_t> d,
                   std::int64_t now);
  void probe(const ProbeRequest& r);
  void housekeeping();
  void arm_stream();  // the stream timer at the core's next deadline
  void poll_shutdown();
  void add_created(std::int64_t id, scenario::Scenario sc, bool auto_start, const Created& done);
  void log(const nlohmann::json& event) const;

  boost::asio::io_context& io_;
  HubConfig cfg_;
  UdpEndpoint udp_;
  std::unique_ptr<Recorder> recorder_;
  ExperimentController core_;
  boost::asio::steady_timer house_timer_, stream_timer_, shutdown_timer_;
  std::int64_t stream_armed_ns_ = 0;  // the deadline stream_timer_ waits for (0: none)
  std::function<void(const nlohmann::json&)> event_hook_;
  std::map<std::string, std::shared_ptr<EndpointProbe>> probes_;  // by robot name
  std::mutex catalog_mu_;  // the catalog's connection, used on the workers
  std::shared_ptr<int> alive_ = std::make_shared<int>(0);  // handlers outlive no hub
  std::function<void()> shutdown_done_;
  std::int64_t shutdown_deadline_ns_ = 0;
};

}  // namespace testbed::server
