// Offline simulation of a scenario (zero-order hold).
//
// At each control tick t_k = k / control_rate every agent, leaders first, reads its own
// state (or its odometry estimate) and its leader's information at t_k and computes
// its torques; a robot leader's acceleration uses the input it computed at the same
// tick. The torques are then held while every plant is integrated over the period
// with `substeps` RK4 steps. Robots start at rest.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "control/controller.h"
#include "control/odometry.h"
#include "scenario/scenario.h"

namespace testbed::sim {

// One agent at one tick, as logged.
struct AgentTick {
  double t = 0;                // [s]
  std::size_t agent = 0;       // index into scenario::Scenario::agents
  control::RobotState state;   // true state at t, before integration
  control::RobotState used;    // state the controller used (odometry estimate, if any)
  control::ControlOutput out;  // error, inputs computed at t
  Eigen::Vector2d leader_point = Eigen::Vector2d::Zero();  // pd at t
};

// Running statistics of one agent, on every control tick.
struct AgentStats {
  double final_error = 0;           // |e| at the last tick [m]
  double rms_error_2nd_half = 0;    // [m]
  double max_error_2nd_half = 0;    // [m]
  double max_torque = 0;            // max over the run of max(|τr|, |τl|) [N m]
  double time_at_torque_limit = 0;  // [s]
  double last_above_005 = 0;        // last t with |e| > 0.05 m [s]; 0 if never
  double max_z_2nd_half = 0;        // [m/s]
  double max_abs_omega = 0;         // over the run [rad/s]
  double max_estimate_error = 0;    // max |p̂ − p| [m] (odometry agents)
};

// Control ticks of a run: round(duration × control_rate) + 1 (t = 0 .. duration).
long control_tick_count(const scenario::Scenario& scenario);
// Of those, the ticks logged (every control_rate / log_rate-th, from t = 0): the rows
// per agent of samples.csv, the poses per agent behind plot.svg.
long log_tick_count(const scenario::Scenario& scenario);
// The time of control tick k [s] (as Simulator::time() computes it).
double tick_time(const scenario::Scenario& scenario, long k);
// The time of the last logged tick [s].
double last_log_time(const scenario::Scenario& scenario);

class Simulator {
 public:
  explicit Simulator(const scenario::Scenario& scenario);
  ~Simulator();

  // Total number of control ticks: round(duration * control_rate) + 1 (t = 0 .. duration).
  long tick_count() const { return ticks_; }
  long ticks_done() const { return k_; }
  bool done() const { return k_ >= ticks_; }
  double time() const;

  // Evaluate the controllers at the current tick, report every agent to `on_tick`
  // if given, then integrate to the next tick (not after the last one).
  void step(const std::function<void(const AgentTick&)>* on_tick = nullptr);

  // Run to the end; `on_log` receives every agent at every log tick,
  // `on_progress(done, total)` about 100 times.
  void run(const std::function<void(const AgentTick&)>& on_log,
           const std::function<void(long, long)>& on_progress = {});

  const scenario::Scenario& scenario() const { return sc_; }
  const std::vector<AgentStats>& stats() const;
  const control::RobotState& true_state(std::size_t agent) const;

 private:
  struct Agent;
  const scenario::Scenario& sc_;
  std::unique_ptr<control::Trajectory> traj_;
  std::vector<std::size_t> order_;
  std::vector<Agent> agents_;
  mutable std::vector<AgentStats> stats_;
  long ticks_ = 0, k_ = 0;
  int log_every_ = 1;
  double dt_ = 0;
};

}  // namespace testbed::sim
