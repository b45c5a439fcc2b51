#include "sim/simulator.h"

#include <algorithm>
#include <cmath>

#include "common/check.h"
#include "sim/simulated_robot.h"

namespace testbed::sim {

using control::BodyInputs;
using control::ControlOutput;
using control::LeaderInfo;
using control::RobotState;

struct Simulator::Agent {
  Agent(const scenario::AgentSpec& s, int substeps)
      : spec(&s), robot(s.params, s.start, s.odometry, substeps), estimate(s.start, s.params.l) {}
  const scenario::AgentSpec* spec;
  int leader = -1;                      // index of the robot leader, -1 = reference
  SimulatedRobot robot;                 // the plant, its encoders and fixes
  control::OdometryEstimator estimate;  // what the controller believes
  ControlOutput out;                    // computed at the current tick, held over the period
  RobotState used;                      // what the controller saw at the current tick
  double sum_e2_2nd = 0;
  long n_2nd = 0;
};

long control_tick_count(const scenario::Scenario& sc) {
  return std::lround(sc.duration * sc.control_rate) + 1;
}

long log_tick_count(const scenario::Scenario& sc) {
  return (control_tick_count(sc) - 1) / (sc.control_rate / sc.log_rate) + 1;
}

double tick_time(const scenario::Scenario& sc, long k) {
  return static_cast<double>(k) * (1.0 / sc.control_rate);
}

double last_log_time(const scenario::Scenario& sc) {
  return tick_time(sc, (log_tick_count(sc) - 1) * (sc.control_rate / sc.log_rate));
}

Simulator::Simulator(const scenario::Scenario& sc)
    : sc_(sc), traj_(scenario::make_trajectory(sc.reference)) {
  order_ = sc.evaluation_order();
  dt_ = 1.0 / sc.control_rate;
  ticks_ = control_tick_count(sc);
  log_every_ = sc.control_rate / sc.log_rate;
  agents_.reserve(sc.agents.size());
  stats_.resize(sc.agents.size());
  for (const scenario::AgentSpec& spec : sc.agents) {
    Agent& a = agents_.emplace_back(spec, sc.substeps);
    a.leader = spec.follows_reference() ? -1 : sc.agent_index(spec.leader);
  }
}

Simulator::~Simulator() = default;

double Simulator::time() const { return tick_time(sc_, k_); }

const RobotState& Simulator::true_state(std::size_t agent) const {
  return agents_[agent].robot.state();
}

void Simulator::step(const std::function<void(const AgentTick&)>* on_tick) {
  TESTBED_CHECK(!done(), "step() after the last tick");
  const double t = time();
  const bool second_half = t >= sc_.duration / 2;
  const control::ReferenceSample ref = traj_->sample(t);
  const LeaderInfo ref_info = control::leader_from_reference(ref);
  for (std::size_t i : order_) {
    Agent& a = agents_[i];
    const RobotState& truth = a.robot.state();
    const control::Pose2& est = a.estimate.pose();
    a.used = {est.x, est.y, est.theta, truth.v, truth.omega};
    LeaderInfo li = ref_info;
    if (a.leader >= 0) {
      const Agent& l = agents_[static_cast<std::size_t>(a.leader)];
      li = control::leader_from_robot(l.spec->params, l.used, l.out.u);
    }
    a.out = control::compute_control(a.spec->params, a.spec->follower, a.used, li);

    AgentStats& s = stats_[i];
    const double err = a.out.e.norm();
    s.final_error = err;
    if (err > 0.05) s.last_above_005 = t;
    s.max_torque = std::max({s.max_torque, std::abs(a.out.tau.right), std::abs(a.out.tau.left)});
    if (a.out.saturated) s.time_at_torque_limit += dt_;
    s.max_abs_omega = std::max(s.max_abs_omega, std::abs(truth.omega));
    if (a.spec->odometry)
      s.max_estimate_error =
          std::max(s.max_estimate_error, std::hypot(est.x - truth.x, est.y - truth.y));
    if (second_half) {
      a.sum_e2_2nd += err * err;
      ++a.n_2nd;
      s.max_error_2nd_half = std::max(s.max_error_2nd_half, err);
      s.max_z_2nd_half = std::max(s.max_z_2nd_half, a.out.z.norm());
    }
    if (on_tick) (*on_tick)(AgentTick{t, i, truth, a.used, a.out, li.p});
  }
  if (k_ + 1 < ticks_) {
    for (Agent& a : agents_) {
      const SensedPeriod sensed = a.robot.advance(a.out.u, dt_);
      a.estimate.update(sensed.wheels);
      if (sensed.fix) a.estimate.fix(*sensed.fix);
    }
  }
  ++k_;
}

void Simulator::run(const std::function<void(const AgentTick&)>& on_log,
                    const std::function<void(long, long)>& on_progress) {
  const long every = std::max(1L, ticks_ / 100);
  while (!done()) {
    const bool log = on_log && k_ % log_every_ == 0;
    step(log ? &on_log : nullptr);
    if (on_progress && (k_ % every == 0 || done())) on_progress(k_, ticks_);
  }
}

const std::vector<AgentStats>& Simulator::stats() const {
  for (std::size_t i = 0; i < agents_.size(); ++i) {
    const Agent& a = agents_[i];
    stats_[i].rms_error_2nd_half = a.n_2nd ? std::sqrt(a.sum_e2_2nd / a.n_2nd) : 0.0;
  }
  return stats_;
}

}  // namespace testbed::sim
