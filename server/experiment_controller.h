// The server's experiment core: the robot registry, the experiments and their lifecycle,
// the reference stream, the leader relay, the leader-loss policy, E-STOP rounds, and what
// all of that records and tells. No clock, no socket, no timer, no thread (as
// robot_client/robot_agent.h): every entry point takes the monotonic time `now_ns`
// [ns, protocol::monotonic_ns] and a message or a command, and returns what to emit as a
// value (server/outputs.h): the datagrams, numbered by the core in one sequence (the
// commands among them resent by its ReliableSender), the lifecycle's events and an
// endpoint to probe. The store's records go to the Recorder. Results are domain outcomes
// (CommandStatus); the API layer (server/api.*) turns them into HTTP. server/hub.* wires
// it to the socket and the timers and flushes what it returns.
#pragma once

#include <boost/asio/ip/udp.hpp>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "server/experiment.h"
#include "server/outputs.h"
#include "server/recorder.h"
#include "server/reliable_sender.h"
#include "server/robot_registry.h"
#include "server/store_policy.h"

namespace testbed::server {

// What a command came to. The body is the JSON the API answers with, whatever the status.
enum class CommandStatus {
  kOk,
  kCreated,
  kInvalid,  // a scenario that does not parse
  kNoSuchExperiment,
  kBusy,                  // another experiment is running
  kFinished,              // the experiment has ended (or is ending)
  kRefusedByDaemon,       // a daemon refused its ASSIGN
  kWaitingForDaemons,     // not every agent is assigned yet
  kNeedsSimulatedPlants,  // a time scale other than 1 with a hardware robot
  kStoreNotRecording,     // the store cannot record (its writer failed)
  kStoreFailed,           // the catalog cannot record the experiment (the disk, a lock)
  kStoreError,            // the catalog refused it otherwise
};
const char* to_string(CommandStatus s);

struct CommandResult {
  CommandStatus status = CommandStatus::kOk;
  nlohmann::json body;
  bool ok() const { return status == CommandStatus::kOk || status == CommandStatus::kCreated; }
};

// A command's outcome and what it emits.
struct [[nodiscard]] Commanded {
  CommandResult result;
  Outputs out;
};

struct ControllerConfig {
  double time_scale = 1;  // experiment seconds per wall second
  std::size_t max_robots = 256;
  int first_experiment_id = 1;                    // ids the controller gives out itself (next_id())
  std::function<double()> wall_clock = unix_now;  // [s since 1970], for records and events
};

// START names a t = 0 this far ahead: time for two resends (ReliableSender::kResendNs)
// before it, so that over a lossy link every daemon still starts at t = 0 (one that does
// not starts late, at the experiment's time, but its robot has stood still meanwhile).
inline constexpr std::int64_t kStartLeadNs = 300'000'000;

// An experiment's catalog row as it is created (controller_records.cpp): `text` is the
// scenario as given ("": its JSON).
db::ExperimentRecord catalog_record(const scenario::Scenario& sc, const std::string& text,
                                    double time_scale, double created_unix);

class ExperimentController {
 public:
  ExperimentController(ControllerConfig config, Recorder& recorder);

  // ---- inputs (experiment_controller.cpp); each returns what to emit.
  // A datagram (header and body) from `from`, received at now_ns; with the probe to run
  // when a HELLO needs one.
  Outputs on_datagram(std::int64_t now_ns, const boost::asio::ip::udp::endpoint& from,
                      std::span<const std::uint8_t> datagram);
  // What the probe of `r` found.
  Outputs on_probe_result(std::int64_t now_ns, const ProbeRequest& r, OldDaemon verdict);
  // Every housekeeping tick (50 ms): the store's health, lost links, resends and give-ups,
  // leaders restored, assignments, an auto-start, an E-STOP round past its time.
  Outputs tick(std::int64_t now_ns);
  // The next REFERENCE is due at next_stream_ns() (0: none): send it, or end at duration.
  Outputs stream(std::int64_t now_ns);
  std::int64_t next_stream_ns() const { return next_stream_ns_; }

  // ---- commands (controller_commands.cpp)
  // Whether an experiment may be created now (kOk), before its id is taken.
  CommandResult can_create() const;
  // An id for an experiment not recorded in a catalog (the store assigns the others).
  int next_id() { return next_id_++; }
  // Adds experiment `id` (its record already in the catalog) and makes it the active one,
  // unless one started since can_create(): then it waits as an older created one.
  Commanded add_experiment(std::int64_t now_ns, int id, scenario::Scenario scenario,
                           bool auto_start);
  Commanded start_experiment(std::int64_t now_ns, int id);
  Commanded stop_experiment(std::int64_t now_ns, int id);
  // Stops every unfinished experiment (reason "server shutdown").
  Outputs stop_all(std::int64_t now_ns);
  bool has_experiment(int id) const { return find(id) != nullptr; }
  // E-STOPs every daemon (resent until each ACKs) and stops the active experiment;
  // {"estop": true, "robots": n}. controller_estop.cpp.
  Commanded estop(std::int64_t now_ns, const std::string& source = "http");
  // No command is waiting for its ACK.
  bool idle() const { return sender_.empty(); }

  // ---- views (controller_views.cpp)
  nlohmann::json robots(std::int64_t now_ns) const;
  CommandResult experiment(std::int64_t now_ns, int id) const;
  nlohmann::json experiments(std::int64_t now_ns) const;
  nlohmann::json current_experiment(std::int64_t now_ns) const;
  nlohmann::json snapshot(std::int64_t now_ns) const;
  void state_arrivals(std::vector<std::int64_t>& arrivals_ns) const;
  nlohmann::json store_json() const;
  std::uint64_t rejected_datagrams() const { return rejected_; }
  const RobotRegistry& registry() const { return registry_; }
  const Experiment* find(int id) const;
  // The running experiment, else the newest created one (nullptr if neither).
  const Experiment* active() const;
  double time_scale() const { return cfg_.time_scale; }
  double wall_now() const { return cfg_.wall_clock(); }

 private:
  // What the entry point under way emits: taken (and cleared) as it returns.
  Outputs take() { return std::exchange(out_, {}); }
  // Numbers `msg` (the next of the server's seqs) and emits it to `to`; returns its seq.
  std::uint32_t send(const boost::asio::ip::udp::endpoint& to, const protocol::Message& msg);
  CommandResult start(std::int64_t now, int id);  // start_experiment, also from tick()
  void on_hello(std::int64_t now, const protocol::Hello& h,
                const boost::asio::ip::udp::endpoint& from, std::uint32_t seq, OldDaemon old,
                std::optional<ProbeRequest>& probe);
  void on_state(std::int64_t now, RobotLink& link, std::uint32_t seq, const protocol::State& s,
                bool newest);
  void relay(std::int64_t now, Experiment& e, const RobotLink& link, std::uint32_t seq,
             const protocol::State& s);
  void send_reliable(std::int64_t now, std::uint32_t robot_id, const protocol::Message& msg,
                     ReliableSender::Done done = {});
  void bind_and_assign(std::int64_t now, Experiment& e);
  void on_assign_answer(std::int64_t now, int id, const std::string& agent, Delivery d,
                        protocol::AckStatus status);
  protocol::Assign make_assign(const Experiment& e, std::size_t agent_index) const;
  void begin(std::int64_t now, Experiment& e);
  void end(std::int64_t now, Experiment& e, ExperimentStatus status, const std::string& reason);
  Experiment* find(int id);
  Experiment* running();
  Experiment* active();
  Experiment* experiment_of(const std::string& name);  // the active one if `name` plays in it
  void event(std::int64_t now, const Experiment* e, const std::string& agent,
             const std::string& kind, const nlohmann::json& detail = {});

  // controller_records.cpp
  void record(db::Record r) { recorder_.record(std::move(r)); }
  void watch_store(std::int64_t now);
  void record_agents(const Experiment& e);
  void record_sample(const Experiment& e, const std::string& agent, std::uint32_t seq,
                     const protocol::State& s);
  void note_state_change(std::int64_t now, const Experiment& e, const std::string& agent,
                         const RobotLink& link, const protocol::State& s);

  // controller_leader_loss.cpp: the formation policy for a lost robot leader.
  void leader_lost(std::int64_t now, Experiment& e, const std::string& leader);
  void leader_back(std::int64_t now, const std::string& leader);
  void restore_leaders(std::int64_t now, Experiment& e);
  void reassign(std::int64_t now, Experiment& e, std::size_t i);

  // controller_estop.cpp
  struct EstopRound;
  struct EstopRequest;
  void on_estop_request(std::int64_t now, const boost::asio::ip::udp::endpoint& from,
                        std::uint32_t seq);
  // Starts a round (or joins the one under way); `done(now, robots, acked)` when it ends.
  int estop_all(std::int64_t now, const std::string& source,
                std::function<void(std::int64_t, int, int)> done);
  void finish_estop(std::int64_t now, const std::shared_ptr<EstopRound>& round);
  void finish_overdue_estop(std::int64_t now);  // a round past kEstopRoundNs

  ControllerConfig cfg_;
  Recorder& recorder_;
  Outputs out_;                 // what the entry point under way emits
  std::uint32_t last_seq_ = 0;  // the seq of the server's last datagram (the first is 1)
  RobotRegistry registry_;
  ReliableSender sender_;
  std::map<int, std::unique_ptr<Experiment>> experiments_;
  int next_id_ = 1;
  int active_id_ = 0;
  std::uint64_t rejected_ = 0;
  std::int64_t reference_seq_ = 0;
  std::int64_t next_stream_ns_ = 0;
  std::map<std::uint32_t, std::pair<double, std::uint32_t>> overrun_events_;  // robot → (t, total)
  std::set<std::string> probing_;                        // names whose old daemon is probed
  std::map<std::string, std::int64_t> refusal_told_ns_;  // by name: its last hello_refused event
  std::shared_ptr<EstopRound> estop_round_;              // the round under way, if any
  std::vector<std::shared_ptr<EstopRequest>> estop_requests_;  // recent UDP requests
  StorePolicy store_policy_;
};

}  // namespace testbed::server
