// The server's shared state (cf. Beast chat-multi's shared_state): the robot registry,
// the experiments and their lifecycle, the reference stream and the leader relay.
// Everything here runs on the one io_context thread; nothing blocks.
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "db/writer.h"
#include "server/endpoint_probe.h"
#include "server/experiment.h"
#include "server/robot_registry.h"
#include "server/store_policy.h"
#include "server/udp_endpoint.h"

namespace testbed::server {

struct HubConfig {
  boost::asio::ip::udp::endpoint udp;  // where daemons reach the server
  double time_scale = 1;               // experiment seconds per wall second
  std::size_t max_robots = 256;
  bool verbose = true;                 // lifecycle lines on stderr
  db::Writer* store = nullptr;         // where experiments are recorded (none: not recorded)
  // A connection of its own for creating experiments, which assigns their ids. Creating
  // is the one synchronous write, and it happens only while no experiment runs.
  db::Store* catalog = nullptr;
  int first_experiment_id = 1;         // without a store
  UdpAuthConfig auth = {};             // the lab key (--key), or none: loopback only
};

// An API answer: an HTTP status and a JSON body.
struct ApiReply {
  int status = 200;
  nlohmann::json body;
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
  std::uint64_t rejected_datagrams() const { return rejected_; }
  // Datagrams received, by authentication result (protocol::AuthResult); those that were
  // not ok never reached the hub. GET /api/udp.
  protocol::AuthCounts auth_counts() const { return udp_.auth_counts(); }
  // {"key": bool, "sent", "send_failures", "rejected_datagrams", "auth": {"ok", ...}}.
  nlohmann::json udp_report() const;

  ApiReply robots() const;
  ApiReply create_experiment(const std::string& scenario_text, bool auto_start = false);
  ApiReply create_experiment(scenario::Scenario scenario, bool auto_start,
                             const std::string& text = "");
  // Whether the hub holds experiment `id` (the current server's experiments).
  bool has_experiment(int id) const { return find(id) != nullptr; }
  ApiReply start_experiment(int id);
  ApiReply stop_experiment(int id);
  // E-STOPs every daemon (resent until each ACKs) and stops the active experiment;
  // {"estop": true, "robots": n}. hub_estop.cpp, with the UDP path below.
  ApiReply estop(const std::string& source = "http");
  ApiReply experiment(int id) const;
  ApiReply experiments() const;

  // For the telemetry feed (docs/api.md, "WebSocket /ws"), on the io thread:
  // {"type": "snapshot", "t_wall", "experiment", "robots": [...]}: every robot's latest
  // state, its leader and the point it follows.
  nlohmann::json snapshot() const;
  // Appends the arrival time (protocol::monotonic_ns) of the latest STATE of every robot
  // that snapshot() shows with one (Telemetry::StateArrivals).
  void state_arrivals(std::vector<std::int64_t>& arrivals_ns) const;
  // The current experiment (the running one, else the newest created, else the one that
  // ended last) as experiment(id) gives it, or null.
  nlohmann::json current_experiment() const;
  // Called with every event the hub logs, as {"type": "event", ...}; on the io thread.
  void on_event(std::function<void(const nlohmann::json&)> hook) { event_hook_ = std::move(hook); }

 private:
  enum class Outcome { kOk, kRefused, kNoAnswer };
  struct Pending {  // a command resent until its ACK
    std::uint32_t robot_id = 0;
    protocol::MsgType type{};
    protocol::Message msg;
    std::uint32_t first_seq = 0;
    std::int64_t next_ns = 0;
    int tries = 0;
    std::function<void(Outcome)> done;
  };

  void on_datagram(const boost::asio::ip::udp::endpoint& from, std::span<const std::uint8_t> d,
                   std::int64_t now);
  // `old`: what an EndpointProbe found of the daemon that holds the name, if one ran.
  void on_hello(const protocol::Hello& h, const boost::asio::ip::udp::endpoint& from, std::int64_t now,
                std::uint32_t seq, OldDaemon old = OldDaemon::kUnknown);
  // A HELLO with another secret than the name's: probes the old daemon's endpoint (one
  // probe per name at a time; HELLOs meanwhile go unanswered), then answers it.
  void probe_old_daemon(const protocol::Hello& h, const boost::asio::ip::udp::endpoint& from,
                        std::uint32_t seq);
  // `newest`: no newer datagram of this robot has arrived; a late STATE is recorded as a
  // sample but neither replaces the newer state nor is relayed.
  void on_state(RobotLink& link, std::uint32_t seq, const protocol::State& s, bool newest);
  void on_ack(RobotLink& link, const protocol::Ack& a);
  // E-STOP without HTTP (hub_estop.cpp): an ESTOP from an operator's tool (sender
  // protocol::kOperatorId, any endpoint; signed when the lab has a key) E-STOPs every
  // daemon as estop() does, and is answered with ESTOP_REPORTs (docs/protocol.md).
  struct EstopRound;
  struct EstopRequest;
  void on_estop_request(const boost::asio::ip::udp::endpoint& from, std::uint32_t seq);
  // Starts a round (or joins the one under way); `done(robots, acked)` when it ends.
  int estop_all(const std::string& source, std::function<void(int robots, int acked)> done);
  void finish_estop(const std::shared_ptr<EstopRound>& round);
  void housekeeping();
  void poll_shutdown();
  void bind_and_assign(Experiment& e);
  protocol::Assign make_assign(const Experiment& e, std::size_t agent_index) const;
  void begin(Experiment& e, std::int64_t now);
  void stream(int experiment_id);
  void end(Experiment& e, ExperimentStatus status, const std::string& reason);
  void send_reliable(std::uint32_t robot_id, const protocol::Message& msg,
                     std::function<void(Outcome)> done = {});
  Experiment* find(int id);
  const Experiment* find(int id) const;
  Experiment* running();
  Experiment* active();  // the running experiment, or else the newest created one
  void event(const Experiment* e, const std::string& agent, const std::string& kind,
             const nlohmann::json& detail = {});
  // The active experiment if robot `name` plays in it.
  Experiment* experiment_of(const std::string& name);
  void record(db::Record r);
  // The store's health, each housekeeping tick: server/store_policy.h (hub_records.cpp).
  void watch_store();
  nlohmann::json store_json() const;
  void record_agents(const Experiment& e);
  void record_sample(const Experiment& e, const std::string& agent, std::uint32_t seq,
                     const protocol::State& s);
  void note_state_change(const Experiment& e, const std::string& agent, RobotLink& link,
                         const protocol::State& s);
  // The formation policy for a lost robot leader (hub_policy.cpp, server/leader_policy.h).
  void leader_lost(Experiment& e, const std::string& leader);
  void leader_back(const std::string& leader);
  void restore_leaders(Experiment& e);
  // Sends agent i its assignment again as it stands (its leader, or the reference).
  void reassign(Experiment& e, std::size_t i);

  boost::asio::io_context& io_;
  HubConfig cfg_;
  RobotRegistry registry_;
  UdpEndpoint udp_;
  boost::asio::steady_timer house_timer_, stream_timer_;
  std::map<int, std::unique_ptr<Experiment>> experiments_;
  int next_id_ = 1;
  int active_id_ = 0;
  std::vector<Pending> pending_;
  protocol::AckStatus ack_status_ = protocol::AckStatus::kOk;  // of the ACK whose done() runs
  std::uint64_t rejected_ = 0;
  std::int64_t reference_seq_ = 0;
  std::map<std::uint32_t, std::pair<double, std::uint32_t>> overrun_events_;  // robot → (t, total)
  std::function<void(const nlohmann::json&)> event_hook_;
  std::map<std::string, std::shared_ptr<EndpointProbe>> probes_;  // by robot name
  std::map<std::string, std::int64_t> refusal_told_ns_;  // by name: its last hello_refused event
  std::shared_ptr<int> alive_ = std::make_shared<int>(0);  // probes' handlers outlive no hub
  std::shared_ptr<EstopRound> estop_round_;                    // the round under way, if any
  std::vector<std::shared_ptr<EstopRequest>> estop_requests_;  // recent UDP requests
  StorePolicy store_policy_;
  std::function<void()> shutdown_done_;
  std::int64_t shutdown_deadline_ns_ = 0;
};

}  // namespace testbed::server
