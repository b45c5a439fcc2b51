// A leader chain run two ways on simulated time, for tests/robot_client/leader_chain_test.cpp:
// offline (sim::Simulator, every follower reads its leader at the same tick) and "live" without
// processes (one RobotAgent over a SimDrive per agent, every agent ticking at the same instants,
// each follower given its leader's STATE relayed as the server relays it: a LEADER_STATE made of
// the report, delivered a configurable latency after the report's tick, at the report cadence the
// server assigns). Everything is inline so each test executable compiles its own copy.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "control/trajectory.h"
#include "protocol/robot_params.h"
#include "robot_client/robot_agent.h"
#include "robot_client/sim_drive.h"
#include "scenario/scenario.h"
#include "sim/simulator.h"
#include "tests/robot_client/chain_scenario.h"

namespace testbed::robot::test {

// The chain of chain_scenario.h (chain_scenario_json), parsed.
inline scenario::Scenario chain_scenario(int n, int control_rate, int log_rate, double duration) {
  return scenario::parse_scenario(chain_scenario_json(n, control_rate, log_rate, duration), "chain");
}

// Peak |e| over every agent and tick [m], the agent and time of it, and the last tick's
// largest |e|; non-finite errors count as infinite.
struct ChainResult {
  double peak = 0;
  std::size_t peak_agent = 0;
  double peak_t = 0;
  double final_max = 0;
  std::vector<double> peak_by_agent;
  void note(std::size_t agent, double t, double e) {
    if (!std::isfinite(e)) e = INFINITY;
    if (peak_by_agent.size() <= agent) peak_by_agent.resize(agent + 1, 0.0);
    peak_by_agent[agent] = std::max(peak_by_agent[agent], e);
    if (e > peak) peak = e, peak_agent = agent, peak_t = t;
  }
};

inline ChainResult run_offline(const scenario::Scenario& sc) {
  sim::Simulator sim(sc);
  ChainResult r;
  const std::function<void(const sim::AgentTick&)> note = [&](const sim::AgentTick& k) {
    r.note(k.agent, k.t, k.out.e.norm());
    if (sim.ticks_done() + 1 == sim.tick_count())
      r.final_max = std::max(r.final_max, k.out.e.norm());
  };
  while (!sim.done()) sim.step(&note);
  return r;
}

// The live cadence of the relay.
struct LiveCadence {
  // Experiment time from a leader's tick to its LEADER_STATE's arrival at the follower [s]:
  // the STATE's trip to the server, the relay and the trip on. A follower ticking at the
  // same instant as its leader sees the leader's state of this tick only if this is 0 and the
  // leader ticked first (the offline order); any latency > 0 leaves it the previous report.
  double latency = 0.002;
  // Report rate [Hz]; 0: as the server assigns it (protocol::Assign::report_rate).
  int report_rate = 0;
  // A follower of a robot waits for its leader's STATE of its tick, kLeaderWait periods past
  // the tick at most, as the daemon's loop does (RobotDaemon::await_leader); else it ticks at once.
  bool wait = false;
};

inline protocol::Assign chain_assign(const scenario::Scenario& sc, std::size_t i, int report_rate) {
  const scenario::AgentSpec& a = sc.agents[i];
  protocol::Assign m;
  m.experiment = 1;
  m.agent.assign(a.id);
  if (!a.follows_reference()) {
    m.leader_is_robot = 1;
    m.leader_id = static_cast<std::uint32_t>(sc.agent_index(a.leader) + 1);
  }
  m.leader_name.assign(a.leader);
  const control::FollowerConfig& f = a.follower;
  m.lx_off = f.lx_off, m.ly_off = f.ly_off;
  m.ly_comp = static_cast<std::uint8_t>(f.ly_comp);
  m.ly_derivatives = f.ly_derivatives;
  m.Ke = f.gains.Ke, m.Kz = f.gains.Kz, m.L = f.gains.L;
  m.control_rate = static_cast<std::uint16_t>(sc.control_rate);
  m.report_rate = static_cast<std::uint16_t>(report_rate);
  m.hold_timeout = sc.hold_timeout, m.stop_timeout = sc.stop_timeout;
  m.has_sim = 1;
  m.sim_params = protocol::to_wire(a.params);
  m.start_x = a.start.x, m.start_y = a.start.y, m.start_theta = a.start.theta;
  return m;
}

// The reference as the server streams it (hub.cpp stream_reference).
inline protocol::Reference wire_reference(const control::ReferenceSample& s) {
  const control::LeaderInfo li = control::leader_from_reference(s);
  protocol::Reference r;
  r.experiment = 1;
  r.t = s.t;
  r.p = {s.p.x(), s.p.y()};
  r.dp = {s.dp.x(), s.dp.y()};
  r.ddp = {s.ddp.x(), s.ddp.y()};
  r.d3p = {s.d3p.x(), s.d3p.y()};
  r.vd = li.vd, r.omegad = li.omegad;
  r.vd_dot = li.vd_dot, r.omegad_dot = li.omegad_dot;
  r.vd_ddot = li.vd_ddot, r.omegad_ddot = li.omegad_ddot;
  return r;
}

class LiveChain {
 public:
  LiveChain(const scenario::Scenario& sc, LiveCadence cadence)
      : sc_(sc), cadence_(cadence), traj_(scenario::make_trajectory(sc.reference)) {
    const int report_rate = cadence.report_rate > 0
                                ? cadence.report_rate
                                : std::min(sc.control_rate, std::max(sc.log_rate, 50));
    order_ = sc.evaluation_order();
    agents_.resize(sc.agents.size());
    for (std::size_t i = 0; i < sc.agents.size(); ++i) {
      Agent& a = agents_[i];
      const scenario::AgentSpec& spec = sc.agents[i];
      a.drive = std::make_unique<SimDrive>(SimSetup{spec.params, spec.start, std::nullopt});
      a.agent = std::make_unique<RobotAgent>(
          AgentDefaults{spec.params, sc.control_rate, report_rate}, *a.drive);
      a.leader = spec.follows_reference() ? -1 : sc.agent_index(spec.leader);
      Command assign;
      assign.kind = CommandKind::kAssign;
      assign.assign = chain_assign(sc, i, report_rate);
      ok_ = ok_ && a.agent->handle(assign);
      Command start;
      start.kind = CommandKind::kStart;
      start.start.experiment = 1;
      start.start.start_time_ns = 1'000'000'000;
      start.start.time_scale = 1;
      ok_ = ok_ && a.agent->handle(start);
    }
  }

  bool ok() const { return ok_; }

  ChainResult run() {
    ChainResult r;
    const double dt = 1.0 / sc_.control_rate;
    const long ticks = std::lround(sc_.duration * sc_.control_rate) + 1;
    const long stream_every = std::max(1, sc_.control_rate / sc_.stream_rate);
    std::uint32_t seq = 0;
    for (long k = 0; k < ticks; ++k) {
      const double t = static_cast<double>(k) * dt;
      if (k % stream_every == 0) {  // the reference stream, as the server sends it
        Pending p{t + cadence_.latency, {}};
        p.in.kind = InputKind::kReference;
        p.in.experiment = 1;
        p.in.seq = ++seq;
        p.in.reference = wire_reference(traj_->sample(t));
        for (Agent& a : agents_)
          if (a.leader < 0) a.queue.push_back(p);
      }
      // Every agent ticks at t, leaders first; one that waits for its leader computes when the
      // leader's report of the tick arrives (or at the end of its wait), and reports then.
      for (std::size_t i : order_) {
        Agent& a = agents_[i];
        double at = std::max(t, a.busy_until);  // a tick computed late delays the next
        take(a, at);
        if (cadence_.wait && a.leader >= 0 &&
            awaits_leader_tick(a.input, 1, t, sc_.control_rate)) {
          const double until = t + kLeaderWait * dt;
          at = until;
          for (const Pending& p : a.queue)
            if (p.in.leader.t >= t - 0.5 * dt && p.arrival <= until) {
              at = p.arrival;
              break;
            }
          take(a, at);
        }
        a.busy_until = at;
        const TickOutput out = a.agent->tick(a.input);
        a.drive->apply(out.tau);
        if (!out.report_due) continue;
        const protocol::State& s = out.state;
        a.last_error = std::hypot(s.ex, s.ey);
        if (!std::isfinite(a.last_error)) a.last_error = INFINITY;
        r.note(i, s.t, a.last_error);
        relay(i, s, ++seq, at);
      }
    }
    r.final_max = 0;
    for (const Agent& a : agents_) r.final_max = std::max(r.final_max, a.last_error);
    return r;
  }

 private:
  struct Pending {
    double arrival;
    InputSample in;
  };
  struct Agent {
    std::unique_ptr<SimDrive> drive;
    std::unique_ptr<RobotAgent> agent;
    int leader = -1;
    InputSample input;
    std::deque<Pending> queue;
    double last_error = 0;  // |e| of its last report [m]
    double busy_until = 0;  // when it computed its last tick [s]
  };

  // Delivers to `a` what has arrived by time `at` (the newest is its input).
  static void take(Agent& a, double at) {
    while (!a.queue.empty() && a.queue.front().arrival <= at + 1e-12) {
      a.input = a.queue.front().in;
      a.queue.pop_front();
    }
  }

  // As Hub::on_state relays a STATE to the followers of its robot.
  void relay(std::size_t from, const protocol::State& s, std::uint32_t seq, double sent) {
    Pending p{sent + cadence_.latency, {}};
    p.in.kind = InputKind::kLeader;
    p.in.experiment = 1;
    p.in.seq = seq;
    p.in.leader = {1,   static_cast<std::uint32_t>(from + 1), seq, s.t,     s.x, s.y,
                   s.theta, s.v, s.omega, s.v_dot, s.omega_dot};
    for (Agent& a : agents_)
      if (a.leader == static_cast<int>(from)) a.queue.push_back(p);
  }

  const scenario::Scenario& sc_;
  LiveCadence cadence_;
  std::unique_ptr<control::Trajectory> traj_;
  std::vector<std::size_t> order_;
  std::vector<Agent> agents_;
  bool ok_ = true;
};

}  // namespace testbed::robot::test
