#include "robot_client/robot_agent.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "control/motion_limits.h"
#include "protocol/robot_params.h"
#include "scenario/scenario.h"

namespace testbed::robot {

using protocol::Mode;
using protocol::StopReason;

namespace {

control::WheelTorques clamp(const control::RobotParams& p, control::WheelTorques t) {
  if (!p.max_torque) return t;
  const double m = *p.max_torque;
  return {std::clamp(t.right, -m, m), std::clamp(t.left, -m, m)};
}

// The follower law an ASSIGN carries; false if it is not a valid one.
bool follower_of(const protocol::Assign& a, control::FollowerConfig& f) {
  if (a.ly_comp > 2) return false;
  f = {};
  f.lx_off = a.lx_off, f.ly_off = a.ly_off;
  f.ly_comp = static_cast<control::LyCompMode>(a.ly_comp);
  f.ly_derivatives = a.ly_derivatives != 0;
  f.gains = {a.Ke, a.Kz, a.L};
  try {
    f.validate();
  } catch (const std::invalid_argument&) {
    return false;
  }
  return true;
}

// Why the law's output cannot be applied, or "" if it can.
std::string check_law(const control::RobotParams& p, const control::RobotState& s,
                      const control::ControlOutput& out) {
  if (!std::isfinite(out.u.u1) || !std::isfinite(out.u.u2) || !out.e.allFinite())
    return "control law: a non-finite input or error (diverged, or absurd data)";
  const double a = control::linear_acceleration(p, s.v, out.u.u1);
  const double alpha = control::angular_acceleration(p, s.omega, out.u.u2);
  if (std::abs(a) > kLawAccelBound || std::abs(alpha) > kLawAccelBound) {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "control law: asks for %.3g m/s² and %.3g rad/s² (bound %.0f; diverged, or "
                  "absurd data)",
                  a, alpha, kLawAccelBound);
    return buf;
  }
  return "";
}

// Why an ASSIGN cannot be taken (kOk: it can), with the law and the plant it would set:
// every value within the bounds a scenario has (docs/scenarios.md, "Bounds").
protocol::AckStatus vet_assign(const protocol::Assign& a, bool simulated,
                               control::FollowerConfig& f, control::RobotParams& p) {
  using protocol::AckStatus;
  if (!follower_of(a, f)) return AckStatus::kBadLaw;
  try {
    if (a.has_sim && simulated) p = protocol::from_wire(a.sim_params);
    p.validate();
  } catch (const std::invalid_argument&) {
    return AckStatus::kBadRobot;
  }
  if (a.has_odometry && (a.ticks_per_rev > INT_MAX || a.fix_every > INT_MAX))
    return AckStatus::kBadRobot;
  if (a.control_rate == 0 || a.control_rate > scenario::kMaxControlRate || a.report_rate == 0 ||
      a.report_rate > a.control_rate)
    return AckStatus::kBadRate;
  if (!scenario::live_timeouts_valid(a.hold_timeout, a.stop_timeout))
    return AckStatus::kBadTimeouts;
  return AckStatus::kOk;
}

}  // namespace

RobotAgent::RobotAgent(const AgentDefaults& defaults, Drive& drive, Simulation* simulation)
    : defaults_(defaults),
      drive_(drive),
      simulation_(simulation),
      params_(defaults.params),
      estimate_({}, defaults.params.l),
      rate_(defaults.control_rate),
      report_rate_(defaults.report_rate) {}

bool RobotAgent::handle(const Command& c) {
  refusal_ = protocol::AckStatus::kRefused;
  switch (c.kind) {
    case CommandKind::kAssign: {
      const protocol::Assign& a = c.assign;
      // The experiment it already plays: a resend, or a change of whom it follows.
      if (a.experiment == experiment_ && mode_ != Mode::kIdle) return retarget(a);
      control::FollowerConfig f;
      control::RobotParams p = params_;
      refusal_ = vet_assign(a, simulation_ != nullptr, f, p);
      if (refusal_ != protocol::AckStatus::kOk) return false;
      if (a.has_sim && simulation_) {
        SimSetup setup{p, {a.start_x, a.start_y, a.start_theta}, std::nullopt};
        if (a.has_odometry) {
          scenario::OdometrySpec o;
          o.encoder = {static_cast<int>(a.ticks_per_rev), a.zeta, a.noise, a.seed};
          o.fix_every = static_cast<int>(a.fix_every);
          setup.odometry = o;
        }
        simulation_->reset(setup);
        estimate_ = control::OdometryEstimator(setup.start, p.l);
      } else {
        // Hardware: the lab places the robot at the scenario's start pose, and odometry
        // starts there (the ASSIGN carries it with the sim block); the plant stays the robot's.
        const control::Pose2 start = a.has_sim ? control::Pose2{a.start_x, a.start_y, a.start_theta}
                                               : estimate_.pose();
        estimate_ = control::OdometryEstimator(start, p.l);
      }
      params_ = p;
      follower_ = f;
      experiment_ = a.experiment;
      leader_is_robot_ = a.leader_is_robot != 0;
      leader_id_ = a.leader_id;
      rate_ = a.control_rate;
      report_rate_ = a.report_rate;
      hold_timeout_ = a.hold_timeout;
      stop_timeout_ = a.stop_timeout;
      mode_ = Mode::kAssigned;
      stop_reason_ = StopReason::kNone;
      started_ = false;
      k_ = 0;
      waiting_since_ = 0;
      fresh_since_ = followable_since_ = -1;
      latency_.reset(), seen_seq_ = 0;
      used_seq_ = 0, used_arrival_ns_ = 0, used_t_ = 0;  // no input of this experiment yet
      rejoining_ = rejoin_armed_ = false;
      coast_ticks_ = 0;
      law_fault_.clear();
      return true;
    }
    case CommandKind::kStart:
      if (started_ && c.start.experiment == experiment_) return true;  // a resend
      if (mode_ == Mode::kEstopped || c.start.experiment != experiment_ || experiment_ == 0)
        return false;
      if (c.start.time_scale != 1.0 && !simulation_) return false;
      time_scale_ = c.start.time_scale;
      start_server_ns_ = c.start.start_time_ns;
      start_ns_ = c.start.start_time_ns - offset_ns_;
      started_ = true;
      // A START handled after its t = 0 (a resent one, or one to a daemon that rejoins a
      // running experiment) starts at the experiment's current tick: this daemon's time is
      // then the experiment's, as the server's and every other daemon's.
      k_ = c.now_ns > start_ns_
               ? static_cast<long>(std::ceil(static_cast<double>(c.now_ns - start_ns_) * 1e-9 *
                                             time_scale_ * rate_))
               : 0;
      waiting_since_ = time();
      fresh_since_ = followable_since_ = -1;
      latency_.reset(), seen_seq_ = 0;
      mode_ = Mode::kRunning;
      stop_reason_ = StopReason::kNone;
      // A START handled after its t = 0 is a rejoin (a daemon back mid-run); one on time is
      // the experiment's start, which the law does without limits (the paper's runs).
      rejoining_ = false;
      rejoin_armed_ = k_ > 0;
      return true;
    case CommandKind::kStop:
      if (c.experiment != experiment_) return true;  // not ours (an old experiment's STOP)
      if (mode_ != Mode::kEstopped) {
        mode_ = started_ ? Mode::kStopped : Mode::kIdle;
        stop_reason_ = StopReason::kCommand;
      }
      started_ = false;
      return true;
    case CommandKind::kEstop:
      mode_ = Mode::kEstopped;
      stop_reason_ = StopReason::kEstop;
      started_ = false;
      return true;
  }
  return false;
}

bool RobotAgent::retarget(const protocol::Assign& a) {
  control::FollowerConfig f;
  if (!follower_of(a, f)) return refusal_ = protocol::AckStatus::kBadLaw, false;
  const bool other = leader_is_robot_ != (a.leader_is_robot != 0) || leader_id_ != a.leader_id;
  follower_ = f;
  leader_is_robot_ = a.leader_is_robot != 0;
  leader_id_ = a.leader_id;
  if (other) {
    waiting_since_ = time();  // the new leader's data has stop_timeout to come
    fresh_since_ = followable_since_ = -1;
    latency_.reset(), seen_seq_ = 0;
  }
  return true;
}

bool RobotAgent::resync(std::int64_t now_ns) {
  if (!started_ || now_ns <= start_ns_) return false;
  const long due = static_cast<long>(
      std::ceil(static_cast<double>(now_ns - start_ns_) * 1e-9 * time_scale_ * rate_));
  if (due <= k_) return false;
  coast_ticks_ = due - k_;
  k_ = due;
  rejoin_armed_ = true;
  return true;
}

protocol::Mode RobotAgent::reported_mode() const {
  if (drive_fault_ || law_fault()) return Mode::kFault;
  if (rejoining_ && (mode_ == Mode::kRunning || mode_ == Mode::kHolding)) return Mode::kRejoining;
  return mode_;
}

void RobotAgent::update_rejoin(Mode was, bool law_used) {
  const bool following = mode_ == Mode::kRunning || mode_ == Mode::kHolding;
  // Back from a timeout stop: rejoining whatever |e| (a follower of a robot near its slot
  // still has a leader that rejoins, and keeps up with it only within its own limits).
  if (was == Mode::kStopped && following && !rejoining_)
    rejoining_ = true, rejoin_near_since_ = -1, ++rejoins_;
  // Back from holding, the robot was following its extrapolated leader all along: no rejoin
  // (a lossy link makes many). After a resync or a late START: rejoining if far from its slot.
  if (!following) {
    if (mode_ != Mode::kStopped) rejoining_ = rejoin_armed_ = false;  // STOP, ESTOP, idle
    return;
  }
  if (!law_used) return;
  const double e = last_out_.e.norm();
  if (rejoin_armed_) {
    rejoin_armed_ = false;
    if (e > kRejoinError && !rejoining_) rejoining_ = true, rejoin_near_since_ = -1, ++rejoins_;
  }
}

std::int64_t RobotAgent::tick_deadline_ns() const {
  return start_ns_ +
         static_cast<std::int64_t>(static_cast<double>(k_) * 1e9 / (rate_ * time_scale_));
}

bool RobotAgent::usable(const InputSample& in) const {
  if (in.experiment != experiment_ || experiment_ == 0) return false;
  if (leader_is_robot_) return in.kind == InputKind::kLeader && in.leader.leader_id == leader_id_;
  return in.kind == InputKind::kReference;
}

bool RobotAgent::current(const InputSample& in) const {
  // Data from stop_timeout before the START or the change of leader is not the stream
  // waited for (the last state of a leader followed before it was lost): none yet.
  return usable(in) && in.t() >= waiting_since_ - stop_timeout_;
}

void RobotAgent::update_mode(const InputSample& in) {
  if (mode_ != Mode::kRunning && mode_ != Mode::kHolding &&
      !(mode_ == Mode::kStopped && stop_reason_ == StopReason::kTimeout))
    return;
  const bool have = current(in);
  // Age of the newest input in experiment time, beyond the link's own latency (since
  // START or a change of leader, before the first one): the daemon's own tick clock
  // against the input's time stamp, so a stall of this process does not age its data,
  // while a silent server or leader does. The latency allowed is at most stop_timeout.
  if (have && in.seq != seen_seq_) {
    seen_seq_ = in.seq;
    latency_.arrived(time(), time() - in.t());
  }
  const double lag = std::clamp(latency_.value(), -stop_timeout_, stop_timeout_);
  const double age = have ? time() - in.t() - lag : time() - waiting_since_;
  const bool fresh = have && age <= hold_timeout_;      // to run on
  const bool followable = have && age <= stop_timeout_;  // to extrapolate and follow
  // For how long each has held on end: a link slower than hold_timeout (time scale 10
  // makes 40 ms 0.4 s) never brings fresh data, yet its data is followed, holding.
  fresh_since_ = fresh ? (fresh_since_ < 0 ? time() : fresh_since_) : -1;
  followable_since_ = followable ? (followable_since_ < 0 ? time() : followable_since_) : -1;
  if (age > stop_timeout_) {
    mode_ = Mode::kStopped;
    stop_reason_ = StopReason::kTimeout;
  } else if (mode_ == Mode::kStopped) {
    // After a timeout stop: at once on fresh data, or once data has been followable for
    // hold_timeout on end (not on every datagram that squeezes under stop_timeout).
    if (fresh || time() - followable_since_ >= hold_timeout_) {
      mode_ = fresh ? Mode::kRunning : Mode::kHolding;
      stop_reason_ = StopReason::kNone;
    }
  } else if (!have) {
    mode_ = Mode::kRunning;  // waiting for the first data, for stop_timeout at most
  } else if (!fresh) {
    mode_ = Mode::kHolding;
  } else if (mode_ == Mode::kRunning || time() - fresh_since_ >= hold_timeout_) {
    mode_ = Mode::kRunning;  // back from holding once data has been fresh for hold_timeout
  }
}

control::BodyInputs RobotAgent::controlled_stop(const control::RobotState& s) const {
  // m v̇ = −η v + u1 with u1 = η v − m v / τ gives v̇ = −v / τ (and likewise for ω).
  return {params_.eta * s.v - params_.m * s.v / kStopTimeConstant,
          params_.gamma * s.omega - params_.J * s.omega / kStopTimeConstant};
}

TickOutput RobotAgent::tick(const InputSample& in) {
  const double dt = 1.0 / rate_;
  if (coast_ticks_ > 0) {  // after a resync: a simulated plant coasts through the gap
    for (; coast_ticks_ > 0; --coast_ticks_) {
      const DriveReading c = drive_.coast(dt);
      estimate_.update(c.wheels);
      if (c.fix) estimate_.fix(*c.fix);
    }
  }
  const DriveReading r = drive_.read(dt);
  if (r.fault() && !drive_fault_) ++faults_;
  drive_fault_ = r.fault();
  drive_status_ = r.status;
  if (r.fault()) last_fault_ = r.status;
  estimate_.update(r.wheels);
  if (r.fix) estimate_.fix(*r.fix);
  const control::Pose2& est = estimate_.pose();
  const control::RobotState s{est.x, est.y, est.theta, r.v, r.omega};

  const Mode was = mode_;
  update_mode(in);
  control::BodyInputs u{};
  last_out_ = {};
  const bool have = current(in);
  const bool law = (mode_ == Mode::kRunning || mode_ == Mode::kHolding) && have;
  if (law) {
    last_out_ =
        control::compute_control(params_, follower_, s, extrapolate(in, time(), hold_timeout_));
    u = last_out_.u;
    used_seq_ = in.seq, used_arrival_ns_ = in.arrival_ns, used_t_ = in.t();
    if (law_fault_.empty()) law_fault_ = check_law(params_, s, last_out_);
  } else if (mode_ == Mode::kStopped || mode_ == Mode::kRunning || mode_ == Mode::kHolding) {
    // Stopped, or waiting for its (new) leader's first data: a controlled stop, which is
    // no torque at all for a robot at rest. Stopped on a timeout with data of its leader,
    // it still reports how far it is from where the law would take it.
    if (mode_ == Mode::kStopped && stop_reason_ == StopReason::kTimeout && have)
      last_out_.e =
          control::compute_control(params_, follower_, s, extrapolate(in, time(), hold_timeout_)).e;
    u = controlled_stop(s);
  }
  update_rejoin(was, law);
  if (law && rejoining_) {
    const control::LimitedInputs lim = control::limit_motion(params_, s.v, s.omega, u, dt);
    u = lim.u;
    if (lim.limited || last_out_.e.norm() > kRejoinError)
      rejoin_near_since_ = -1;
    else if (rejoin_near_since_ < 0)
      rejoin_near_since_ = time();
    if (rejoin_near_since_ >= 0 && time() - rejoin_near_since_ >= kRejoinSettle)
      rejoining_ = false;  // back on its slot
  }
  if (r.fault() || law_fault()) u = {};  // the drive or the law cannot be trusted: zero torque
  TickOutput out;
  out.tau = clamp(params_, control::to_torques(params_, u));
  const control::BodyInputs applied = control::to_inputs(params_, out.tau);
  last_out_.u = applied;
  last_out_.tau = out.tau;

  const bool active = started_ || mode_ == Mode::kStopped;
  const long every = active ? std::max(1, rate_ / std::max(1, report_rate_)) : std::max(1, rate_ / 5);
  if (++since_report_ >= every) {
    since_report_ = 0;
    out.report_due = true;
    fill_state(out.state, s, in);
    exec_max_us_ = 0;
  }
  ++k_;
  return out;
}

void RobotAgent::fill_state(protocol::State& st, const control::RobotState& s,
                            const InputSample& in) const {
  st.experiment = experiment_;
  st.t = time();
  st.mode = reported_mode();  // rejoining, fault: reported; the state machine goes on
  st.stop_reason = stop_reason_;
  st.x = s.x, st.y = s.y, st.theta = s.theta;
  if (simulation_) {
    const control::Pose2 p = simulation_->true_pose();
    st.has_true_pose = 1;
    st.true_x = p.x, st.true_y = p.y, st.true_theta = p.theta;
  }
  st.v = s.v, st.omega = s.omega;
  st.v_dot = control::linear_acceleration(params_, s.v, last_out_.u.u1);
  st.omega_dot = control::angular_acceleration(params_, s.omega, last_out_.u.u2);
  // A law that faulted may have left a non-finite error: the report stays decodable (every
  // double on the wire is finite), its mode says `fault`.
  auto finite = [](double x) { return std::isfinite(x) ? x : 0.0; };
  st.ex = finite(last_out_.e.x()), st.ey = finite(last_out_.e.y());
  st.u1 = last_out_.u.u1, st.u2 = last_out_.u.u2;
  st.tau_r = last_out_.tau.right, st.tau_l = last_out_.tau.left;
  st.input_seq = used_seq_;
  st.input_arrival_ns = used_arrival_ns_;
  st.input_age = used_seq_ ? time() - used_t_ : 0;
  (void)in;
  st.overruns = overruns_;
  st.ticks = static_cast<std::uint32_t>(k_);
  st.exec_time_max_us = exec_max_us_;
  st.rtt_ns = rtt_ns_;
  st.clock_offset_ns = offset_ns_;
}

}  // namespace testbed::robot
