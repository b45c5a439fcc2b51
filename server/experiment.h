// One experiment: a scenario played live by robot daemons, and where it stands.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "control/trajectory.h"
#include "server/divergence.h"
#include "scenario/scenario.h"

namespace testbed::server {

// Wall-clock time for records: seconds since the Unix epoch, and ISO 8601 UTC.
double unix_now();
std::string iso8601(double unix_seconds);

enum class ExperimentStatus { kCreated, kRunning, kFinished, kStopped, kAborted };
const char* to_string(ExperimentStatus s);

// Where an agent's ASSIGN stands. unbound → bound (a daemon of its name is connected) →
// sending (ASSIGN sent, resent until its ACK) → assigned, or refused (the daemon's ACK said
// no: sticky, the experiment must be created again), or back to bound (no answer, or the
// daemon came back without its assignment: sent again).
enum class Assignment { kUnbound, kBound, kSending, kAssigned, kRefused };
const char* to_string(Assignment a);

// What an agent with a robot leader follows (leader_loss "reference",
// server/leader_policy.h). kLeader: its scenario's leader (for an agent that follows the
// reference in the scenario, always this). kReference: the reference with the offsets of
// its leader chain composed, while its robot leader is lost. kToReference / kToLeader: a
// re-ASSIGN to that route waits for its ACK; meanwhile it gets both streams (its daemon
// keeps one slot of each).
enum class Route { kLeader, kReference, kToReference, kToLeader };
const char* to_string(Route r);

// One agent of an experiment and the daemon that plays it. The transitions are the
// methods; each names the states it leaves from, and is a no-op from the others.
class ExperimentAgent {
 public:
  explicit ExperimentAgent(std::string agent_id) : id(std::move(agent_id)) {}

  std::string id;                             // agent id = daemon name
  std::optional<control::Pose2> last_pose{};  // from its newest STATE in this experiment

  std::uint32_t robot_id() const { return robot_id_; }  // 0 while unbound
  Assignment assignment() const { return assignment_; }
  bool assigned() const { return assignment_ == Assignment::kAssigned; }
  bool refused() const { return assignment_ == Assignment::kRefused; }
  const std::string& refusal() const { return refusal_; }  // why, as its ACK said
  // An ASSIGN is due: bound, neither sent nor answered.
  bool needs_assign() const { return assignment_ == Assignment::kBound; }
  Route route() const { return route_; }
  // Its route is (or is becoming) the reference in place of its robot leader.
  bool on_reference() const { return route_ == Route::kReference || route_ == Route::kToReference; }
  bool switching() const { return route_ == Route::kToReference || route_ == Route::kToLeader; }

  // The daemon `robot` plays it (a new id: its assignment is due again). A refusal stays.
  void bind(std::uint32_t robot);
  // No daemon plays it any more (an older experiment taking the daemons back). A refusal stays.
  void unbind();
  void assign_sent();                       // bound → sending
  void assign_acked();                      // sending → assigned
  void assign_refused(std::string reason);  // sending → refused
  void assign_unanswered();                 // sending → bound: sent again
  // Its daemon came back without its assignment: sending / assigned → bound; a switch
  // under way is dropped (the new ASSIGN has the route as it stands).
  void daemon_restarted();
  // leader_loss "reference": the route it is to follow (a switch under way keeps its target
  // and is restarted by the caller).
  void follow_reference();
  void follow_leader();
  void switch_sent();   // kReference → kToReference, kLeader → kToLeader
  void switch_ended();  // kToReference → kReference, kToLeader → kLeader

 private:
  std::uint32_t robot_id_ = 0;
  Assignment assignment_ = Assignment::kUnbound;
  std::string refusal_{};
  Route route_ = Route::kLeader;
};

class Experiment {
 public:
  // `*_unix`: the wall-clock time of the change [s since 1970] (created, started, ended in
  // to_json); the core passes its own wall clock in.
  Experiment(int id, scenario::Scenario scenario, double time_scale, bool auto_start,
             double created_unix = unix_now());

  int id() const { return id_; }
  const scenario::Scenario& scenario() const { return sc_; }
  const control::Trajectory& reference() const { return *traj_; }
  ExperimentStatus status() const { return status_; }
  const std::string& stop_reason() const { return stop_reason_; }
  double time_scale() const { return time_scale_; }
  bool auto_start() const { return auto_start_; }
  bool finished() const {
    return status_ != ExperimentStatus::kCreated && status_ != ExperimentStatus::kRunning;
  }

  std::vector<ExperimentAgent>& agents() { return agents_; }
  const std::vector<ExperimentAgent>& agents() const { return agents_; }
  ExperimentAgent* agent(const std::string& id);
  // The index of agent i's robot leader, or nullopt when it follows the reference (checked
  // once at construction: parse_scenario proves every leader names an agent).
  std::optional<std::size_t> leader_index(std::size_t i) const { return leader_index_.at(i); }
  const ExperimentAgent* agent_of_robot(std::uint32_t robot_id) const;
  ExperimentAgent* agent_of_robot(std::uint32_t robot_id);
  bool all_assigned() const;
  // Agent i gets the REFERENCE stream: it follows the reference, by the scenario or because
  // its robot leader is lost, or it is switching to or from it.
  bool streams_reference(std::size_t i) const;
  // Agent i gets its robot leader's states relayed: it has one and follows it (or is
  // switching back to it).
  bool relays_leader(std::size_t i) const;
  std::vector<std::string> waiting_for() const;  // agents not yet assigned
  // Sees every robot's newest STATE while it runs (issue 12.4).
  DivergenceMonitor& divergence() { return divergence_; }

  // Experiment time [s] at the server's monotonic time now_ns (0 before start).
  double time_at(std::int64_t now_ns) const;
  std::int64_t start_ns() const { return start_ns_; }

  void mark_started(std::int64_t start_ns, double started_unix = unix_now());
  void mark_ended(ExperimentStatus s, const std::string& reason, std::int64_t now_ns,
                  double ended_unix = unix_now());

  // Status, times and agents; `live` adds each agent's latest |e| and mode.
  nlohmann::json to_json(std::int64_t now_ns) const;

 private:
  int id_;
  scenario::Scenario sc_;
  std::unique_ptr<control::Trajectory> traj_;
  double time_scale_;
  bool auto_start_;
  ExperimentStatus status_ = ExperimentStatus::kCreated;
  std::string stop_reason_;
  std::vector<ExperimentAgent> agents_;
  std::vector<std::optional<std::size_t>> leader_index_;
  DivergenceMonitor divergence_;
  std::int64_t start_ns_ = 0;
  double created_unix_ = 0, started_unix_ = 0, ended_unix_ = 0;
  double ended_t_ = 0;
};

}  // namespace testbed::server
