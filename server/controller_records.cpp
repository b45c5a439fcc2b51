// The core's records for the experiment store: the experiment's catalog row, its agents,
// samples, and the events that state changes become. Part of ExperimentController.
#include <nlohmann/json.hpp>

#include "common/build_info.h"
#include "scenario/config_json.h"
#include "server/experiment_controller.h"

namespace testbed::server {

using nlohmann::json;

db::ExperimentRecord catalog_record(const scenario::Scenario& sc, const std::string& text,
                                    double time_scale, double created_unix) {
  db::ExperimentRecord rec;
  rec.name = sc.name;
  rec.kind = "live";
  rec.status = "created";
  rec.scenario = text.empty() ? sc.source_json.dump(2) : text;
  rec.software_version = kSoftwareVersion;
  rec.git_commit = kGitCommit;
  rec.created = created_unix;
  rec.duration = sc.duration;
  rec.time_scale = time_scale;
  return rec;
}

void ExperimentController::watch_store(std::int64_t now) {
  const std::optional<db::StoreHealth> health = recorder_.health();
  if (!health) return;
  const db::StoreHealth& h = *health;
  const StoreReaction r = store_policy_.update(h);
  Experiment* e = active();
  if (r.recreated) event(now, e, "", "store_recreated", {{"incident", h.incident}});
  if (r.failed) {
    event(now, e, "", "store_failed", {{"error", h.error}, {"disk_full", h.disk_full}});
    // Recorded when the store writes again (db::Writer keeps it), as is the stop.
    if (Experiment* run = running())
      end(now, *run, ExperimentStatus::kStopped, "store failed: " + h.error);
  }
  if (r.recovered) event(now, e, "", "store_recovered", {{"lost_samples", h.lost}});
}

json ExperimentController::store_json() const {
  const std::optional<db::StoreHealth> h = recorder_.health();
  return h ? store_health_json(*h) : json();
}

void ExperimentController::record_agents(const Experiment& e) {
  const auto& specs = e.scenario().agents;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const scenario::AgentSpec& a = specs[i];
    const RobotLink* l = registry_.by_id(e.agents()[i].robot_id());
    const bool hardware = l && l->plant == protocol::PlantKind::kHardware;
    const control::RobotParams& p = hardware ? l->params : a.params;
    db::AgentRecord r;
    r.experiment = e.id();
    r.agent = a.id;
    r.daemon = l ? l->name : "";
    r.plant = hardware ? "hardware" : "sim";
    r.robot = hardware ? l->name : a.robot;
    r.params = scenario::to_json(p).dump();
    r.leader = a.leader;
    r.lx_off = a.follower.lx_off;
    r.ly_off = a.follower.ly_off;
    r.ly_comp = control::to_string(a.follower.ly_comp);
    r.gains = scenario::to_json(a.follower.gains).dump();
    record(std::move(r));
  }
}

void ExperimentController::record_sample(const Experiment& e, const std::string& agent,
                                         std::uint32_t seq, const protocol::State& s) {
  db::SampleRecord r;
  r.experiment = e.id();
  r.agent = agent;
  r.t = s.t;
  r.seq = seq;
  r.x = s.x, r.y = s.y, r.theta = s.theta, r.v = s.v, r.omega = s.omega;
  r.ex = s.ex, r.ey = s.ey, r.u1 = s.u1, r.u2 = s.u2, r.tau_r = s.tau_r, r.tau_l = s.tau_l;
  if (s.has_true_pose) r.true_x = s.true_x, r.true_y = s.true_y, r.true_theta = s.true_theta;
  if (s.input_seq) r.latency = s.input_age;
  r.overruns = s.overruns;
  r.mode = protocol::to_string(s.mode);
  record(std::move(r));
}

// Mode transitions and bursts of control overruns become events.
void ExperimentController::note_state_change(std::int64_t now, const Experiment& e,
                                             const std::string& agent, const RobotLink& link,
                                             const protocol::State& s) {
  const bool same_run = link.state && link.state->experiment == s.experiment;
  if (!same_run || link.state->mode != s.mode)
    event(now, &e, agent, "mode",
          {{"mode", protocol::to_string(s.mode)}, {"reason", protocol::to_string(s.stop_reason)}});
  // Overruns: one event per agent per 5 s of experiment time at most, with the count since
  // the last one (a burst), so that a loaded machine does not flood the record.
  auto& [last_t, last_total] = overrun_events_[link.id];
  if (!same_run) last_t = 0, last_total = 0;
  if (s.overruns > last_total && s.t - last_t >= 5.0) {
    event(now, &e, agent, "overruns", {{"new", s.overruns - last_total}, {"total", s.overruns}});
    last_t = s.t;
    last_total = s.overruns;
  }
}

}  // namespace testbed::server
