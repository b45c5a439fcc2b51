// The core's inputs: datagrams, the housekeeping tick, the reference stream, and the
// assignment and lifecycle of experiments. Commands are in controller_commands.cpp, views
// in controller_views.cpp, records in controller_records.cpp, the leader-loss policy in
// controller_leader_loss.cpp, E-STOP in controller_estop.cpp.
#include "server/experiment_controller.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "control/controller.h"
#include "protocol/robot_params.h"
#include "server/leader_policy.h"

namespace testbed::server {

using boost::asio::ip::udp;
using nlohmann::json;

ExperimentController::ExperimentController(ControllerConfig config, Recorder& recorder)
    : cfg_(std::move(config)),
      recorder_(recorder),
      registry_(cfg_.max_robots),
      next_id_(cfg_.first_experiment_id) {}

std::uint32_t ExperimentController::send(const udp::endpoint& to, const protocol::Message& msg) {
  out_.datagrams.push_back({to, msg, ++last_seq_});
  return last_seq_;
}

Experiment* ExperimentController::find(int id) {
  auto it = experiments_.find(id);
  return it == experiments_.end() ? nullptr : it->second.get();
}
const Experiment* ExperimentController::find(int id) const {
  auto it = experiments_.find(id);
  return it == experiments_.end() ? nullptr : it->second.get();
}
Experiment* ExperimentController::running() {
  Experiment* e = find(active_id_);
  return e && e->status() == ExperimentStatus::kRunning ? e : nullptr;
}
Experiment* ExperimentController::active() {
  Experiment* e = find(active_id_);
  return e && !e->finished() ? e : nullptr;
}
const Experiment* ExperimentController::active() const {
  const Experiment* e = find(active_id_);
  return e && !e->finished() ? e : nullptr;
}
Experiment* ExperimentController::experiment_of(const std::string& name) {
  Experiment* e = active();
  return e && e->agent(name) ? e : nullptr;
}

void ExperimentController::event(std::int64_t now, const Experiment* e, const std::string& agent,
                                 const std::string& kind, const json& detail) {
  const double wall = cfg_.wall_clock();
  // Before its start, an experiment's record keeps only what keeps it from starting.
  if (e && (e->status() != ExperimentStatus::kCreated || kind == "refused")) {
    db::EventRecord r;
    r.experiment = e->id();
    r.t = e->time_at(now);
    r.wall = wall;
    if (!agent.empty()) r.agent = agent;
    r.kind = kind;
    r.detail = detail.is_null() ? "{}" : detail.dump();
    record(std::move(r));
  }
  out_.events.push_back({{"type", "event"},
                         {"t_wall", wall},
                         {"experiment", e ? json(e->id()) : json()},
                         {"status", e ? json(to_string(e->status())) : json()},
                         {"t", e ? json(e->time_at(now)) : json()},
                         {"agent", agent.empty() ? json() : json(agent)},
                         {"kind", kind},
                         {"detail", detail.is_null() ? json::object() : detail}});
}

// ---------------------------------------------------------------- datagrams

Outputs ExperimentController::on_datagram(std::int64_t now, const udp::endpoint& from,
                                          std::span<const std::uint8_t> d) {
  const protocol::Decoded m = protocol::decode(d);
  if (!m.ok()) return ++rejected_, take();
  if (std::holds_alternative<protocol::Estop>(m.message) &&
      m.header.sender == protocol::kOperatorId) {
    on_estop_request(now, from, m.header.seq);  // from testbed-estop (controller_estop.cpp)
    return take();
  }
  if (const auto* h = std::get_if<protocol::Hello>(&m.message)) {
    on_hello(now, *h, from, m.header.seq, OldDaemon::kUnknown, out_.probe);
    return take();
  }
  RobotLink* link = registry_.by_id(m.header.sender);
  if (!link || link->endpoint != from) return ++rejected_, take();  // unknown: it must HELLO
  if (!link->connected) {
    link->connected = true;
    event(now, experiment_of(link->name), link->name, "recovered");
    leader_back(now, link->name);
  }
  link->last_seen_ns = now;
  // A copy of a datagram already received is dropped (counted in the link).
  const RobotLink::Arrival arrival = link->arrive(m.header.seq);
  if (arrival == RobotLink::Arrival::kDuplicate) return take();
  if (const auto* s = std::get_if<protocol::State>(&m.message))
    on_state(now, *link, m.header.seq, *s, arrival == RobotLink::Arrival::kNewest);
  else if (const auto* a = std::get_if<protocol::Ack>(&m.message))
    sender_.on_ack(now, link->id, *a);
  else if (const auto* p = std::get_if<protocol::Ping>(&m.message))
    send(from, protocol::Pong{p->ping_id, m.header.send_time_ns, now});
  return take();
}

void ExperimentController::on_hello(std::int64_t now, const protocol::Hello& h,
                                    const udp::endpoint& from, std::uint32_t seq, OldDaemon old,
                                    std::optional<ProbeRequest>& probe) {
  RobotLink* link = nullptr;
  const auto r = registry_.hello(h, from, now, link, old);
  if (r == RobotRegistry::HelloResult::kUnproven) {
    // One probe per name at a time; HELLOs meanwhile go unanswered.
    const std::string name = h.name.str();
    const RobotLink* holder = registry_.by_name(name);
    if (holder && probing_.insert(name).second)
      probe = ProbeRequest{h, from, holder->endpoint, seq};
    return;
  }
  if (r == RobotRegistry::HelloResult::kNameInUse || r == RobotRegistry::HelloResult::kFull) {
    send(from, protocol::Welcome{0, r == RobotRegistry::HelloResult::kFull
                                        ? protocol::WelcomeStatus::kFull
                                        : protocol::WelcomeStatus::kNameInUse});
    return;
  }
  const bool fresh = link->received == 0;  // a new daemon process (or a new link)
  link->last_seen_ns = now;
  link->account(seq);
  send(from, protocol::Welcome{link->id, protocol::WelcomeStatus::kOk});
  if (!fresh) return;  // a repeated HELLO
  event(now, experiment_of(link->name), link->name,
        r == RobotRegistry::HelloResult::kNew ? "joined" : "rejoined",
        {{"plant", protocol::to_string(link->plant)},
         {"endpoint", from.address().to_string() + ":" + std::to_string(from.port())},
         {"restarted", r == RobotRegistry::HelloResult::kRestarted}});
  // A daemon that comes back has lost its assignment: assign it again.
  if (Experiment* e = active())
    for (auto& a : e->agents())
      if (a.robot_id() == link->id) a.daemon_restarted();
  sender_.forget(link->id);
  if (r != RobotRegistry::HelloResult::kNew) leader_back(now, link->name);  // kBack, kRestarted
}

Outputs ExperimentController::on_probe_result(std::int64_t now, const ProbeRequest& req,
                                              OldDaemon v) {
  const std::string name = req.hello.name.str();
  probing_.erase(name);
  if (const RobotLink* l = registry_.by_name(name); l && l->endpoint != req.old)
    v = OldDaemon::kAlive;  // the holder moved meanwhile: what was probed is not it
  auto& told = refusal_told_ns_[name];
  if (v == OldDaemon::kAlive && (told == 0 || now - told > 10'000'000'000)) {  // one in 10 s
    told = now;
    auto text = [](const udp::endpoint& e) {
      return e.address().to_string() + ":" + std::to_string(e.port());
    };
    event(now, experiment_of(name), name, "hello_refused",
          {{"endpoint", text(req.from)},
           {"holder", text(req.old)},
           {"reason", "another process holds the name: its daemon's socket is still open"}});
  }
  std::optional<ProbeRequest> again;  // kAlive or kGone: never asks for another probe
  on_hello(now, req.hello, req.from, req.seq, v, again);
  return take();
}

void ExperimentController::on_state(std::int64_t now, RobotLink& link, std::uint32_t seq,
                                    const protocol::State& s, bool newest) {
  Experiment* run = running();
  ExperimentAgent* mine = run && s.experiment == static_cast<std::uint32_t>(run->id())
                              ? run->agent_of_robot(link.id)
                              : nullptr;
  if (mine) {
    if (newest) note_state_change(now, *run, mine->id, link, s);
    record_sample(*run, mine->id, seq, s);  // a late one is a sample of the robot's past
  }
  if (!newest) return;  // never replaces a newer state, never relayed
  // A robot whose |e| passes the scenario's divergence_bound ends the experiment: its robots'
  // controlled stop and a `diverged` event, not a law commanding ever larger torques (12.4).
  // Judged while its law runs unlimited (or has just faulted): a stopped robot reports how
  // far its slot has moved on while it waits, and one rejoining within its motion limits
  // falls behind at first by design; for those only a non-finite |e| is divergence.
  using protocol::Mode;
  const bool judged = s.mode == Mode::kRunning || s.mode == Mode::kHolding ||
                      s.mode == Mode::kFault ||
                      ((s.mode == Mode::kRejoining || s.mode == Mode::kStopped) &&
                       !(std::isfinite(s.ex) && std::isfinite(s.ey)));
  if (mine && judged)
    if (const auto d = run->divergence().note(mine->id, s.t, s.ex, s.ey)) {
      event(now, run, d->agent, "diverged",
            {{"error", d->error}, {"t", d->t}, {"bound", run->divergence().bound()}});
      end(now, *run, ExperimentStatus::kStopped, "diverged");
    }
  if (mine && s.mode != Mode::kIdle && s.mode != Mode::kAssigned)
    mine->last_pose = s.has_true_pose ? control::Pose2{s.true_x, s.true_y, s.true_theta}
                                      : control::Pose2{s.x, s.y, s.theta};
  link.state = s;
  link.state_seq = seq;
  link.state_arrival_ns = link.last_seen_ns;  // the datagram's arrival (on_datagram's now)
  link.latency.used(s.input_seq, link.last_seen_ns);
  ++link.states;
  link.rtt_ns = s.rtt_ns;
  link.clock_offset_ns = s.clock_offset_ns;
  Experiment* e = running();
  if (!e || s.experiment != static_cast<std::uint32_t>(e->id())) return;
  // A leader not started yet (assigned, or rejoining) reports no experiment time: nothing
  // a follower could use, and its time stamp would make the leader's next states look old.
  if (s.mode == Mode::kIdle || s.mode == Mode::kAssigned) return;
  relay(now, *e, link, seq, s);
}

// Relays a leader's STATE to every follower of it, the moment it arrives.
void ExperimentController::relay(std::int64_t now, Experiment& e, const RobotLink& link,
                                 std::uint32_t seq, const protocol::State& s) {
  const ExperimentAgent* me = e.agent_of_robot(link.id);
  if (!me) return;
  const auto mi = static_cast<std::size_t>(me - e.agents().data());
  const protocol::LeaderState ls{static_cast<std::uint32_t>(e.id()),
                                 link.id,
                                 seq,
                                 s.t,
                                 s.x,
                                 s.y,
                                 s.theta,
                                 s.v,
                                 s.omega,
                                 s.v_dot,
                                 s.omega_dot};
  for (std::size_t i = 0; i < e.agents().size(); ++i) {
    if (e.leader_index(i) != mi || !e.relays_leader(i)) continue;
    if (RobotLink* f = registry_.by_id(e.agents()[i].robot_id()))
      f->latency.sent(send(f->endpoint, ls), now);
  }
}

void ExperimentController::send_reliable(std::int64_t now, std::uint32_t robot_id,
                                         const protocol::Message& msg, ReliableSender::Done done) {
  const RobotLink* link = registry_.by_id(robot_id);
  if (!link) {
    if (done) done(now, Delivery::kNoAnswer, protocol::AckStatus::kOk);
    return;
  }
  out_.datagrams.push_back(
      sender_.send(now, robot_id, link->endpoint, msg, ++last_seq_, std::move(done)));
}

// ---------------------------------------------------------------- housekeeping

Outputs ExperimentController::tick(std::int64_t now) {
  watch_store(now);
  for (RobotLink* l : registry_.sweep(now)) {
    event(now, experiment_of(l->name), l->name, "lost");
    if (Experiment* e = running(); e && e->agent(l->name)) leader_lost(now, *e, l->name);
  }
  ReliableSender::Due due = sender_.poll(now, [this](std::uint32_t id) -> const udp::endpoint* {
    const RobotLink* l = registry_.by_id(id);
    return l ? &l->endpoint : nullptr;
  });
  for (const ReliableSender::Resend& r : due.resends) send(r.to, r.msg);  // each a new seq
  for (ReliableSender::Done& done : due.gave_up)
    done(now, Delivery::kNoAnswer, protocol::AckStatus::kOk);
  if (Experiment* e = active()) {
    if (e->status() == ExperimentStatus::kRunning) restore_leaders(now, *e);
    bind_and_assign(now, *e);
    if (e->status() == ExperimentStatus::kCreated && e->auto_start() && e->all_assigned() &&
        store_policy_.recording()) {
      const CommandResult r = start(now, e->id());
      if (!r.ok()) event(now, e, "", "start_failed", r.body);
    }
  }
  finish_overdue_estop(now);
  return take();
}

// ---------------------------------------------------------------- assignment

protocol::Assign ExperimentController::make_assign(const Experiment& e, std::size_t i) const {
  const scenario::AgentSpec& a = e.scenario().agents[i];
  const scenario::Scenario& sc = e.scenario();
  const ExperimentAgent& ea = e.agents()[i];
  protocol::Assign m;
  m.experiment = static_cast<std::uint32_t>(e.id());
  m.agent.assign(a.id);
  const std::optional<std::size_t> li = e.leader_index(i);
  const bool robot_leader = li && !ea.on_reference();
  if (robot_leader) {
    m.leader_is_robot = 1;
    m.leader_id = e.agents()[*li].robot_id();
  }
  m.leader_name.assign(robot_leader ? a.leader : std::string("reference"));
  const control::FollowerConfig f = robot_leader ? a.follower : composed_follower(sc, i);
  m.lx_off = f.lx_off, m.ly_off = f.ly_off;
  m.ly_comp = static_cast<std::uint8_t>(f.ly_comp);
  m.ly_derivatives = f.ly_derivatives;
  m.Ke = f.gains.Ke, m.Kz = f.gains.Kz, m.L = f.gains.L;
  // Every narrowing below is within the parser's bounds (scenario/scenario.h).
  static_assert(scenario::kMaxControlRate <= std::numeric_limits<std::uint16_t>::max());
  m.control_rate = static_cast<std::uint16_t>(sc.control_rate);
  // A robot leader reports every tick: its followers compute each tick on its state of that
  // tick, as offline (docs/control.md, Finding 5); the others at the log rate, 50 Hz at least.
  const bool leads = std::any_of(sc.agents.begin(), sc.agents.end(),
                                 [&](const scenario::AgentSpec& f) { return f.leader == a.id; });
  m.report_rate = static_cast<std::uint16_t>(
      leads ? sc.control_rate : std::min(sc.control_rate, std::max(sc.log_rate, 50)));
  m.hold_timeout = sc.hold_timeout, m.stop_timeout = sc.stop_timeout;
  m.has_sim = 1;  // a hardware daemon keeps its own robot but starts its odometry at the pose
  m.sim_params = protocol::to_wire(a.params);
  // A robot whose daemon restarts mid-experiment goes on from where it was last seen (a
  // simulated plant is put there; a hardware robot's odometry starts there).
  const control::Pose2 start =
      e.status() == ExperimentStatus::kRunning && ea.last_pose ? *ea.last_pose : a.start;
  m.start_x = start.x, m.start_y = start.y, m.start_theta = start.theta;
  if (a.odometry) {
    m.has_odometry = 1;
    m.ticks_per_rev = static_cast<std::uint32_t>(a.odometry->encoder.ticks_per_rev);
    m.zeta = a.odometry->encoder.zeta, m.noise = a.odometry->encoder.noise;
    m.seed = a.odometry->encoder.seed;
    m.fix_every = static_cast<std::uint32_t>(a.odometry->fix_every);
  }
  return m;
}

void ExperimentController::bind_and_assign(std::int64_t now, Experiment& e) {
  auto& agents = e.agents();
  for (auto& a : agents) {
    const RobotLink* l = registry_.by_name(a.id);
    if (l && l->connected) a.bind(l->id);
  }
  for (std::size_t i = 0; i < agents.size(); ++i) {
    ExperimentAgent& a = agents[i];
    if (!a.needs_assign()) continue;
    if (const auto li = e.leader_index(i); li && agents[*li].robot_id() == 0)
      continue;  // its leader's daemon is not here yet
    a.assign_sent();
    send_reliable(
        now, a.robot_id(), make_assign(e, i),
        [this, id = e.id(), agent = a.id](std::int64_t t, Delivery d, protocol::AckStatus st) {
          on_assign_answer(t, id, agent, d, st);
        });
  }
}

void ExperimentController::on_assign_answer(std::int64_t now, int id, const std::string& agent,
                                            Delivery d, protocol::AckStatus status) {
  Experiment* e = find(id);
  ExperimentAgent* a = e ? e->agent(agent) : nullptr;
  // Not sending any more: the daemon came back, or its route changed, meanwhile; the
  // ASSIGN sent next has the assignment as it stands.
  if (!a || a->assignment() != Assignment::kSending) return;
  if (d == Delivery::kNoAnswer) return a->assign_unanswered();
  if (d == Delivery::kRefused) {
    a->assign_refused(protocol::to_string(status));
    event(now, e, agent, "refused", {{"command", "ASSIGN"}, {"reason", a->refusal()}});
    return;
  }
  a->assign_acked();
  event(now, e, agent, "assigned");
  // A daemon that rejoins a running experiment starts again at once.
  if (e->status() == ExperimentStatus::kRunning)
    send_reliable(now, a->robot_id(),
                  protocol::Start{static_cast<std::uint32_t>(id), e->start_ns(), e->time_scale()});
}

// ---------------------------------------------------------------- lifecycle

void ExperimentController::begin(std::int64_t now, Experiment& e) {
  const std::int64_t t0 = now + kStartLeadNs;
  e.mark_started(t0, cfg_.wall_clock());
  record(db::StatusUpdate{e.id(), "running", cfg_.wall_clock(), 0, ""});
  record_agents(e);
  for (const auto& a : e.agents())
    send_reliable(now, a.robot_id(),
                  protocol::Start{static_cast<std::uint32_t>(e.id()), t0, e.time_scale()});
  event(now, &e, "", "started",
        {{"time_scale", e.time_scale()}, {"duration", e.scenario().duration}});
  next_stream_ns_ = t0;
}

Outputs ExperimentController::stream(std::int64_t now) {
  Experiment* e = running();
  if (!e || next_stream_ns_ == 0) return take();
  const int id = e->id();
  const double t = e->time_at(now);
  if (t >= e->scenario().duration) {
    end(now, *e, ExperimentStatus::kFinished, "duration");
    return take();
  }
  const control::ReferenceSample r = e->reference().sample(t);
  const control::LeaderInfo li = control::leader_from_reference(r);
  const protocol::Reference ref{static_cast<std::uint32_t>(id),
                                t,
                                {r.p.x(), r.p.y()},
                                {r.dp.x(), r.dp.y()},
                                {r.ddp.x(), r.ddp.y()},
                                {r.d3p.x(), r.d3p.y()},
                                li.vd,
                                li.omegad,
                                li.vd_dot,
                                li.omegad_dot,
                                li.vd_ddot,
                                li.omegad_ddot};
  record(db::ReferenceRecord{id, ++reference_seq_, t, r.p.x(), r.p.y(), r.dp.x(), r.dp.y(),
                             r.ddp.x(), r.ddp.y(), li.vd, li.omegad});
  for (std::size_t i = 0; i < e->agents().size(); ++i) {
    if (!e->streams_reference(i)) continue;
    if (RobotLink* l = registry_.by_id(e->agents()[i].robot_id()))
      l->latency.sent(send(l->endpoint, ref), now);
  }
  // Absolute deadlines: the stream does not drift with the handler's own latency.
  const double period_ns = 1e9 / (e->scenario().stream_rate * e->time_scale());
  const auto k = static_cast<std::int64_t>(std::floor((now - e->start_ns()) / period_ns)) + 1;
  next_stream_ns_ = e->start_ns() + static_cast<std::int64_t>(k * period_ns);
  return take();
}

void ExperimentController::end(std::int64_t now, Experiment& e, ExperimentStatus status,
                               const std::string& reason) {
  if (e.finished()) return;
  const bool was_running = e.status() == ExperimentStatus::kRunning;
  e.mark_ended(status, reason, now, cfg_.wall_clock());
  if (was_running) next_stream_ns_ = 0;
  for (const auto& a : e.agents())
    if (a.robot_id() && reason != "estop")
      send_reliable(now, a.robot_id(), protocol::Stop{static_cast<std::uint32_t>(e.id())});
  for (const auto& a : e.agents())
    if (const RobotLink* l = registry_.by_id(a.robot_id()); l && was_running)
      event(now, &e, a.id, "link",
            {{"loss_percent", l->loss_percent()},
             {"sequence_gaps", l->gaps},
             {"datagrams", l->received},
             {"rtt_ms", l->rtt_ns * 1e-6},
             {"input_roundtrip_p50_us", l->latency.percentile_us(50)},
             {"input_roundtrip_p99_us", l->latency.percentile_us(99)}});
  event(now, &e, "", to_string(status), {{"reason", reason}, {"t", e.time_at(0)}});
  record(db::StatusUpdate{e.id(), to_string(status), 0, cfg_.wall_clock(), reason});
}

}  // namespace testbed::server
