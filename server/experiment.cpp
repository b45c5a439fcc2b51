#include "server/experiment.h"

#include <chrono>
#include <cmath>
#include <ctime>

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

Experiment::Experiment(int id, scenario::Scenario scenario, double time_scale, bool auto_start)
    : id_(id),
      sc_(std::move(scenario)),
      traj_(scenario::make_trajectory(sc_.reference)),
      time_scale_(time_scale),
      auto_start_(auto_start),
      divergence_(sc_.divergence_bound),
      created_unix_(unix_now()) {
  for (const scenario::AgentSpec& a : sc_.agents) agents_.push_back({a.id});
}

ExperimentAgent* Experiment::agent(const std::string& id) {
  for (auto& a : agents_)
    if (a.id == id) return &a;
  return nullptr;
}

bool Experiment::streams_reference(std::size_t i) const {
  const ExperimentAgent& a = agents_[i];
  return sc_.agents[i].follows_reference() || a.on_reference || a.switching;
}

bool Experiment::relays_leader(std::size_t i) const {
  const ExperimentAgent& a = agents_[i];
  return !sc_.agents[i].follows_reference() && (!a.on_reference || a.switching);
}

const ExperimentAgent* Experiment::agent_of_robot(std::uint32_t robot_id) const {
  for (const auto& a : agents_)
    if (a.robot_id == robot_id && robot_id != 0) return &a;
  return nullptr;
}

bool Experiment::all_assigned() const {
  for (const auto& a : agents_)
    if (!a.assigned) return false;
  return true;
}

std::vector<std::string> Experiment::waiting_for() const {
  std::vector<std::string> w;
  for (const auto& a : agents_)
    if (!a.assigned) w.push_back(a.id);
  return w;
}

double Experiment::time_at(std::int64_t now_ns) const {
  if (status_ == ExperimentStatus::kCreated) return 0;
  if (finished()) return ended_t_;
  return std::max(0.0, (now_ns - start_ns_) * 1e-9 * time_scale_);
}

void Experiment::mark_started(std::int64_t start_ns) {
  start_ns_ = start_ns;
  status_ = ExperimentStatus::kRunning;
  started_unix_ = unix_now();
}

void Experiment::mark_ended(ExperimentStatus s, const std::string& reason, std::int64_t now_ns) {
  ended_t_ = status_ == ExperimentStatus::kRunning ? std::min(time_at(now_ns), sc_.duration) : 0.0;
  status_ = s;
  stop_reason_ = reason;
  ended_unix_ = unix_now();
}

nlohmann::json Experiment::to_json(std::int64_t now_ns) const {
  nlohmann::json agents = nlohmann::json::array();
  for (std::size_t i = 0; i < agents_.size(); ++i) {
    const scenario::AgentSpec& spec = sc_.agents[i];
    agents.push_back({{"id", agents_[i].id},
                      {"leader", spec.leader},
                      {"robot", spec.robot},
                      {"offset", {spec.follower.lx_off, spec.follower.ly_off}},
                      {"robot_id", agents_[i].robot_id},
                      {"assigned", agents_[i].assigned},
                      {"refused", agents_[i].refused}});
    if (agents_[i].refused) agents.back()["refusal"] = agents_[i].refusal;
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
