// One experiment: a scenario played live by robot daemons, and where it stands.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "control/trajectory.h"
#include "scenario/scenario.h"
#include "server/divergence.h"

namespace testbed::server {

enum class ExperimentStatus { kCreated, kRunning, kFinished, kStopped, kAborted };
const char* to_string(ExperimentStatus s);

struct ExperimentAgent {
  std::string id;               // agent id = daemon name
  std::uint32_t robot_id = 0;   // the daemon playing it, once bound
  bool assigned = false;        // the daemon ACKed its ASSIGN
  bool refused = false;         // the daemon refused it
  std::string refusal{};        // why, as its ACK said ("refused: ...")
  std::uint32_t assign_seq = 0; // seq of the outstanding ASSIGN
  // leader_loss "reference": its robot leader is lost, so it follows the reference with the
  // offsets of its leader chain composed (server/leader_policy.h).
  bool on_reference = false;
  bool switching = false;  // a re-ASSIGN to or from the reference waits for its ACK
  std::optional<control::Pose2> last_pose{};  // from its newest STATE in this experiment
};

class Experiment {
 public:
  Experiment(int id, scenario::Scenario scenario, double time_scale, bool auto_start);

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
  const ExperimentAgent* agent_of_robot(std::uint32_t robot_id) const;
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

  void mark_started(std::int64_t start_ns);
  void mark_ended(ExperimentStatus s, const std::string& reason, std::int64_t now_ns);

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
  DivergenceMonitor divergence_;
  std::int64_t start_ns_ = 0;
  double created_unix_ = 0, started_unix_ = 0, ended_unix_ = 0;
  double ended_t_ = 0;
};

// Wall-clock time for records: seconds since the Unix epoch, and ISO 8601 UTC.
double unix_now();
std::string iso8601(double unix_seconds);

}  // namespace testbed::server
