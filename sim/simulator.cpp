#include "sim/simulator.h"

#include <algorithm>
#include <cmath>

#include "control/check.h"

namespace testbed::sim {

using control::BodyInputs;
using control::ControlOutput;
using control::LeaderInfo;
using control::RobotState;

struct Simulator::Agent {
  const AgentSpec* spec = nullptr;
  int leader = -1;          // index of the robot leader, -1 = reference
  RobotState state;         // true plant state
  control::Pose2 estimate;  // odometry estimate (odometry agents)
  std::optional<control::EncoderModel> encoder;
  long periods_since_fix = 0;
  ControlOutput out;  // computed at the current tick, held over the period
  RobotState used;    // what the controller saw at the current tick
  double sum_e2_2nd = 0;
  long n_2nd = 0;
};

Simulator::Simulator(const Scenario& sc) : sc_(sc), traj_(make_trajectory(sc.reference)) {
  order_ = sc.evaluation_order();
  dt_ = 1.0 / sc.control_rate;
  ticks_ = std::lround(sc.duration * sc.control_rate) + 1;
  log_every_ = sc.control_rate / sc.log_rate;
  agents_.resize(sc.agents.size());
  stats_.resize(sc.agents.size());
  for (std::size_t i = 0; i < sc.agents.size(); ++i) {
    const AgentSpec& spec = sc.agents[i];
    Agent& a = agents_[i];
    a.spec = &spec;
    a.leader = spec.follows_reference() ? -1 : sc.agent_index(spec.leader);
    a.state = {spec.start.x, spec.start.y, spec.start.theta, 0.0, 0.0};
    a.estimate = spec.start;
    if (spec.odometry) a.encoder.emplace(spec.odometry->encoder, spec.params.r);
  }
}

Simulator::~Simulator() = default;

double Simulator::time() const { return static_cast<double>(k_) * dt_; }

const RobotState& Simulator::true_state(std::size_t agent) const { return agents_[agent].state; }

void Simulator::step(const std::function<void(const AgentTick&)>* on_tick) {
  TESTBED_CHECK(!done(), "step() after the last tick");
  const double t = time();
  const bool second_half = t >= sc_.duration / 2;
  const control::ReferenceSample ref = traj_->sample(t);
  const LeaderInfo ref_info = control::leader_from_reference(ref);
  for (std::size_t i : order_) {
    Agent& a = agents_[i];
    a.used = a.state;
    if (a.encoder) {
      a.used.x = a.estimate.x;
      a.used.y = a.estimate.y;
      a.used.theta = a.estimate.theta;
    }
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
    s.max_abs_omega = std::max(s.max_abs_omega, std::abs(a.state.omega));
    if (a.encoder)
      s.max_estimate_error = std::max(
          s.max_estimate_error, std::hypot(a.estimate.x - a.state.x, a.estimate.y - a.state.y));
    if (second_half) {
      a.sum_e2_2nd += err * err;
      ++a.n_2nd;
      s.max_error_2nd_half = std::max(s.max_error_2nd_half, err);
      s.max_z_2nd_half = std::max(s.max_z_2nd_half, a.out.z.norm());
    }
    if (on_tick) (*on_tick)(AgentTick{t, i, a.state, a.used, a.out, li.p});
  }
  if (k_ + 1 < ticks_) {
    const double h = dt_ / sc_.substeps;
    for (Agent& a : agents_) {
      const double theta0 = a.state.theta;
      double distance = 0;
      for (int j = 0; j < sc_.substeps; ++j) {
        double ds = 0;
        a.state = control::rk4_step(a.spec->params, a.state, a.out.u, h, &ds);
        distance += ds;
      }
      if (a.encoder) {
        const auto wheels =
            control::wheel_displacements(distance, a.state.theta - theta0, a.spec->params.l);
        const auto measured = a.encoder->read(wheels.right, wheels.left);
        a.estimate =
            control::odometry_update(a.estimate, measured.right, measured.left, a.spec->params.l);
        const int n = a.spec->odometry->fix_every;
        if (n > 0 && ++a.periods_since_fix % n == 0)
          a.estimate = {a.state.x, a.state.y, a.state.theta};
      }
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
