#include "server/experiment.h"

#include <chrono>
#include <cmath>
#include <ctime>
#include <utility>

#include "common/check.h"

namespace testbed::server {

const char* to_string(ExperimentStatus s) {
  switch (s) {
    case ExperimentStatus::kCreated: return "created";
    case ExperimentStatus::kRunning: return "running";
    case ExperimentStatus::kFinished: return "finished";
    case ExperimentStatus::kStopped: return "stopped";
    case ExperimentStatus::kAborted: return "aborted";
  }
  return "?";
}

double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string iso8601(double unix_seconds) {
  if (unix_seconds <= 0) return {};
  const auto secs = static_cast<std::time_t>(std::floor(unix_seconds));
  const int ms = static_cast<int>((unix_seconds - std::floor(unix_seconds)) * 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return buf;
}

const char* to_string(Assignment a) {
  switch (a) {
    case Assignment::kUnbound:
      return "unbound";
    case Assignment::kBound:
      return "bound";
    case Assignment::kSending:
      return "sending";
    case Assignment::kAssigned:
      return "assigned";
    case Assignment::kRefused:
      return "refused";
  }
  return "?";
}

const char* to_string(Route r) {
  switch (r) {
    case Route::kLeader:
      return "leader";
    case Route::kReference:
      return "reference";
    case Route::kToReference:
      return "to_reference";
    case Route::kToLeader:
      return "to_leader";
  }
  return "?";
}

void ExperimentAgent::bind(std::uint32_t robot) {
  if (robot == robot_id_ || robot == 0) return;
  robot_id_ = robot;
  if (assignment_ != Assignment::kRefused) assignment_ = Assignment::kBound;
}

void ExperimentAgent::unbind() {
  robot_id_ = 0;
  if (assignment_ != Assignment::kRefused) assignment_ = Assignment::kUnbound;
}

void ExperimentAgent::assign_sent() {
  if (assignment_ == Assignment::kBound) assignment_ = Assignment::kSending;
}

void ExperimentAgent::assign_acked() {
  if (assignment_ == Assignment::kSending) assignment_ = Assignment::kAssigned;
}

void ExperimentAgent::assign_refused(std::string reason) {
  if (assignment_ != Assignment::kSending) return;
  assignment_ = Assignment::kRefused;
  refusal_ = std::move(reason);
}

void ExperimentAgent::assign_unanswered() {
  if (assignment_ == Assignment::kSending) assignment_ = Assignment::kBound;
}

void ExperimentAgent::daemon_restarted() {
  if (assignment_ == Assignment::kSending || assignment_ == Assignment::kAssigned)
    assignment_ = Assignment::kBound;
  switch_ended();
}

void ExperimentAgent::follow_reference() { route_ = Route::kReference; }

void ExperimentAgent::follow_leader() { route_ = Route::kLeader; }

void ExperimentAgent::switch_sent() {
  if (route_ == Route::kReference)
    route_ = Route::kToReference;
  else if (route_ == Route::kLeader)
    route_ = Route::kToLeader;
}

void ExperimentAgent::switch_ended() {
  if (route_ == Route::kToReference)
    route_ = Route::kReference;
  else if (route_ == Route::kToLeader)
    route_ = Route::kLeader;
}

Experiment::Experiment(int id, scenario::Scenario scenario, double time_scale, bool auto_start,
                       double created_unix)
    : id_(id),
      sc_(std::move(scenario)),
      traj_(scenario::make_trajectory(sc_.reference)),
      time_scale_(time_scale),
      auto_start_(auto_start),
      divergence_(sc_.divergence_bound),
      created_unix_(created_unix) {
  for (const scenario::AgentSpec& a : sc_.agents) {
    agents_.emplace_back(a.id);
    if (a.follows_reference()) {
      leader_index_.emplace_back();
      continue;
    }
    const int li = sc_.agent_index(a.leader);
    TESTBED_CHECK(li >= 0, "Experiment: a leader that names no agent (parse_scenario checks)");
    leader_index_.emplace_back(static_cast<std::size_t>(li));
  }
}

ExperimentAgent* Experiment::agent(const std::string& id) {
  for (auto& a : agents_)
    if (a.id == id) return &a;
  return nullptr;
}

bool Experiment::streams_reference(std::size_t i) const {
  const ExperimentAgent& a = agents_[i];
  return sc_.agents[i].follows_reference() || a.on_reference() || a.switching();
}

bool Experiment::relays_leader(std::size_t i) const {
  const ExperimentAgent& a = agents_[i];
  return !sc_.agents[i].follows_reference() && (!a.on_reference() || a.switching());
}

const ExperimentAgent* Experiment::agent_of_robot(std::uint32_t robot_id) const {
  for (const auto& a : agents_)
    if (a.robot_id() == robot_id && robot_id != 0) return &a;
  return nullptr;
}

ExperimentAgent* Experiment::agent_of_robot(std::uint32_t robot_id) {
  return const_cast<ExperimentAgent*>(std::as_const(*this).agent_of_robot(robot_id));
}

bool Experiment::all_assigned() const {
  for (const auto& a : agents_)
    if (!a.assigned()) return false;
  return true;
}

std::vector<std::string> Experiment::waiting_for() const {
  std::vector<std::string> w;
  for (const auto& a : agents_)
    if (!a.assigned()) w.push_back(a.id);
  return w;
}

double Experiment::time_at(std::int64_t now_ns) const {
  if (status_ == ExperimentStatus::kCreated) return 0;
  if (finished()) return ended_t_;
  return std::max(0.0, (now_ns - start_ns_) * 1e-9 * time_scale_);
}

void Experiment::mark_started(std::int64_t start_ns, double started_unix) {
  start_ns_ = start_ns;
  status_ = ExperimentStatus::kRunning;
  started_unix_ = started_unix;
}

void Experiment::mark_ended(ExperimentStatus s, const std::string& reason, std::int64_t now_ns,
                            double ended_unix) {
  ended_t_ = status_ == ExperimentStatus::kRunning ? std::min(time_at(now_ns), sc_.duration) : 0.0;
  status_ = s;
  stop_reason_ = reason;
  ended_unix_ = ended_unix;
}

nlohmann::json Experiment::to_json(std::int64_t now_ns) const {
  nlohmann::json agents = nlohmann::json::array();
  for (std::size_t i = 0; i < agents_.size(); ++i) {
    const scenario::AgentSpec& spec = sc_.agents[i];
    agents.push_back({{"id", agents_[i].id},
                      {"leader", spec.leader},
                      {"robot", spec.robot},
                      {"offset", {spec.follower.lx_off, spec.follower.ly_off}},
                      {"robot_id", agents_[i].robot_id()},
                      {"assigned", agents_[i].assigned()},
                      {"refused", agents_[i].refused()}});
    if (agents_[i].refused()) agents.back()["refusal"] = agents_[i].refusal();
  }
  return {{"id", id_},
          {"name", sc_.name},
          {"status", to_string(status_)},
          {"stop_reason", stop_reason_},
          {"t", time_at(now_ns)},
          {"duration", sc_.duration},
          {"time_scale", time_scale_},
          {"created", iso8601(created_unix_)},
          {"started", iso8601(started_unix_)},
          {"ended", iso8601(ended_unix_)},
          {"waiting_for", waiting_for()},
          {"agents", agents}};
}

}  // namespace testbed::server
