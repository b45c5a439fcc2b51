#include "server/hub.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "common/build_info.h"
#include "control/controller.h"
#include "protocol/clock.h"
#include "protocol/robot_params.h"
#include "server/leader_policy.h"

namespace testbed::server {

namespace asio = boost::asio;
using asio::ip::udp;
using nlohmann::json;
using protocol::monotonic_ns;

namespace {

constexpr auto kHousekeeping = std::chrono::milliseconds(50);
constexpr std::int64_t kResendNs = 100'000'000;  // resend an un-ACKed command after 100 ms
constexpr int kMaxTries = 30;
// START names a t = 0 this far ahead: time for two resends (kResendNs) before it, so that
// over a lossy link every daemon still starts at t = 0 (one that does not starts late, at
// the experiment's time, but its robot has stood still meanwhile).
constexpr std::int64_t kStartLeadNs = 300'000'000;

ApiReply error(int status, const std::string& message) { return {status, {{"error", message}}}; }

}  // namespace

Hub::Hub(asio::io_context& io, HubConfig config)
    : io_(io),
      cfg_(std::move(config)),
      registry_(cfg_.max_robots),
      udp_(io, cfg_.udp,
           [this](const udp::endpoint& from, std::span<const std::uint8_t> d, std::int64_t now) {
             on_datagram(from, d, now);
           },
           [this] {
             UdpAuthConfig a = std::move(cfg_.auth);  // the endpoint holds the key
             a.verbose = a.verbose && cfg_.verbose;
             return a;
           }()),
      house_timer_(io),
      stream_timer_(io),
      next_id_(cfg_.first_experiment_id) {}

void Hub::start() {
  udp_.start();
  housekeeping();
}

void Hub::record(db::Record r) {
  if (cfg_.store) cfg_.store->push(std::move(r));
}

Experiment* Hub::experiment_of(const std::string& name) {
  Experiment* e = active();
  return e && e->agent(name) ? e : nullptr;
}

void Hub::event(const Experiment* e, const std::string& agent, const std::string& kind,
                const json& detail) {
  // Before its start, an experiment's record keeps only what keeps it from starting.
  if (e && (e->status() != ExperimentStatus::kCreated || kind == "refused")) {
    db::EventRecord r;
    r.experiment = e->id();
    r.t = e->time_at(monotonic_ns());
    r.wall = unix_now();
    if (!agent.empty()) r.agent = agent;
    r.kind = kind;
    r.detail = detail.is_null() ? "{}" : detail.dump();
    record(std::move(r));
  }
  if (event_hook_)
    event_hook_({{"type", "event"},
                 {"t_wall", unix_now()},
                 {"experiment", e ? json(e->id()) : json()},
                 {"status", e ? json(to_string(e->status())) : json()},
                 {"t", e ? json(e->time_at(monotonic_ns())) : json()},
                 {"agent", agent.empty() ? json() : json(agent)},
                 {"kind", kind},
                 {"detail", detail.is_null() ? json::object() : detail}});
  if (!cfg_.verbose) return;
  std::string line = "testbed-server: ";
  if (e) line += "experiment " + std::to_string(e->id()) + ": ";
  if (!agent.empty()) line += agent + " ";
  line += kind;
  if (!detail.is_null()) line += " " + detail.dump();
  std::fprintf(stderr, "%s\n", line.c_str());
}

// ---------------------------------------------------------------- datagrams

json Hub::udp_report() const {
  const protocol::AuthCounts c = udp_.auth_counts();
  json auth = json::object();
  for (std::size_t i = 0; i < protocol::kAuthResults; ++i)
    auth[protocol::to_string(static_cast<protocol::AuthResult>(i))] = c.n[i];
  return {{"key", udp_.has_key()},
          {"sent", udp_.sent()},
          {"send_failures", udp_.send_failures()},
          {"rejected_datagrams", rejected_},
          {"auth", auth}};
}

void Hub::on_datagram(const udp::endpoint& from, std::span<const std::uint8_t> d, std::int64_t now) {
  const protocol::Decoded m = protocol::decode(d);
  if (!m.ok()) return ++rejected_, void();
  if (std::holds_alternative<protocol::Estop>(m.message) &&
      m.header.sender == protocol::kOperatorId)
    return on_estop_request(from, m.header.seq);  // from testbed-estop (hub_estop.cpp)
  if (const auto* h = std::get_if<protocol::Hello>(&m.message))
    return on_hello(*h, from, now, m.header.seq);
  RobotLink* link = registry_.by_id(m.header.sender);
  if (!link || link->endpoint != from) return ++rejected_, void();  // unknown: it must HELLO
  if (!link->connected) {
    link->connected = true;
    event(experiment_of(link->name), link->name, "recovered");
    leader_back(link->name);
  }
  link->last_seen_ns = now;
  // A copy of a datagram already received is dropped (counted in the link).
  const RobotLink::Arrival arrival = link->arrive(m.header.seq);
  if (arrival == RobotLink::Arrival::kDuplicate) return;
  if (const auto* s = std::get_if<protocol::State>(&m.message))
    return on_state(*link, m.header.seq, *s, arrival == RobotLink::Arrival::kNewest);
  if (const auto* a = std::get_if<protocol::Ack>(&m.message)) return on_ack(*link, *a);
  if (const auto* p = std::get_if<protocol::Ping>(&m.message))
    udp_.send(from, protocol::Pong{p->ping_id, m.header.send_time_ns, now});
}

void Hub::on_hello(const protocol::Hello& h, const udp::endpoint& from, std::int64_t now,
                   std::uint32_t seq, OldDaemon old) {
  RobotLink* link = nullptr;
  const auto r = registry_.hello(h, from, now, link, old);
  if (r == RobotRegistry::HelloResult::kUnproven) return probe_old_daemon(h, from, seq);
  if (r == RobotRegistry::HelloResult::kNameInUse || r == RobotRegistry::HelloResult::kFull) {
    udp_.send(from, protocol::Welcome{0, r == RobotRegistry::HelloResult::kFull
                                             ? protocol::WelcomeStatus::kFull
                                             : protocol::WelcomeStatus::kNameInUse});
    return;
  }
  const bool fresh = link->received == 0;  // a new daemon process (or a new link)
  link->last_seen_ns = now;
  link->account(seq);
  udp_.send(from, protocol::Welcome{link->id, protocol::WelcomeStatus::kOk});
  if (!fresh) return;  // a repeated HELLO
  event(experiment_of(link->name), link->name, r == RobotRegistry::HelloResult::kNew ? "joined" : "rejoined",
        {{"plant", protocol::to_string(link->plant)},
         {"endpoint", from.address().to_string() + ":" + std::to_string(from.port())},
         {"restarted", r == RobotRegistry::HelloResult::kRestarted}});
  // A daemon that comes back has lost its assignment: assign it again.
  if (Experiment* e = active())
    for (auto& a : e->agents())
      if (a.robot_id == link->id) a.assigned = false, a.assign_seq = 0, a.switching = false;
  std::erase_if(pending_, [&](const Pending& p) { return p.robot_id == link->id; });
  if (r != RobotRegistry::HelloResult::kNew) leader_back(link->name);  // kBack, kRestarted
}

void Hub::probe_old_daemon(const protocol::Hello& h, const udp::endpoint& from, std::uint32_t seq) {
  const std::string name = h.name.str();
  const RobotLink* holder = registry_.by_name(name);
  if (!holder || probes_.count(name)) return;
  const udp::endpoint old = holder->endpoint;
  auto done = [this, alive = std::weak_ptr<int>(alive_), h, from, seq, name, old](OldDaemon v) {
    if (alive.expired()) return;
    probes_.erase(name);
    const std::int64_t now = monotonic_ns();
    if (const RobotLink* l = registry_.by_name(name); l && l->endpoint != old)
      v = OldDaemon::kAlive;  // the holder moved meanwhile: what was probed is not it
    auto& told = refusal_told_ns_[name];
    if (v == OldDaemon::kAlive && (told == 0 || now - told > 10'000'000'000)) {  // one in 10 s
      told = now;
      auto text = [](const udp::endpoint& e) { return e.address().to_string() + ":" + std::to_string(e.port()); };
      event(experiment_of(name), name, "hello_refused",
            {{"endpoint", text(from)}, {"holder", text(old)},
             {"reason", "another process holds the name: its daemon's socket is still open"}});
    }
    on_hello(h, from, now, seq, v);
  };
  probes_[name] = EndpointProbe::start(io_, old, std::move(done));
}

void Hub::on_state(RobotLink& link, std::uint32_t seq, const protocol::State& s, bool newest) {
  Experiment* run = running();
  const ExperimentAgent* mine = run && s.experiment == static_cast<std::uint32_t>(run->id())
                                    ? run->agent_of_robot(link.id)
                                    : nullptr;
  if (mine) {
    if (newest) note_state_change(*run, mine->id, link, s);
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
      event(run, d->agent, "diverged",
            {{"error", d->error}, {"t", d->t}, {"bound", run->divergence().bound()}});
      end(*run, ExperimentStatus::kStopped, "diverged");
    }
  if (mine && s.mode != protocol::Mode::kIdle && s.mode != protocol::Mode::kAssigned)
    run->agent(mine->id)->last_pose = s.has_true_pose
                                          ? control::Pose2{s.true_x, s.true_y, s.true_theta}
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
  const ExperimentAgent* me = e->agent_of_robot(link.id);
  if (!me) return;
  // A leader not started yet (assigned, or rejoining) reports no experiment time: nothing
  // a follower could use, and its time stamp would make the leader's next states look old.
  if (s.mode == protocol::Mode::kIdle || s.mode == protocol::Mode::kAssigned) return;
  // Relay to every follower of this robot, the moment its STATE arrives.
  const protocol::LeaderState ls{static_cast<std::uint32_t>(e->id()), link.id, seq, s.t, s.x, s.y,
                                 s.theta, s.v, s.omega, s.v_dot, s.omega_dot};
  const auto& specs = e->scenario().agents;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    if (specs[i].leader != me->id || !e->relays_leader(i)) continue;
    if (RobotLink* f = registry_.by_id(e->agents()[i].robot_id))
      f->latency.sent(udp_.send(f->endpoint, ls), protocol::monotonic_ns());
  }
}

void Hub::on_ack(RobotLink& link, const protocol::Ack& a) {
  for (auto it = pending_.begin(); it != pending_.end(); ++it) {
    if (it->robot_id == link.id && it->type == a.acked_type && a.acked_seq >= it->first_seq) {
      auto done = std::move(it->done);
      pending_.erase(it);
      ack_status_ = a.status;
      if (done) done(a.status == protocol::AckStatus::kOk ? Outcome::kOk : Outcome::kRefused);
      return;
    }
  }
}

void Hub::send_reliable(std::uint32_t robot_id, const protocol::Message& msg,
                        std::function<void(Outcome)> done) {
  const RobotLink* link = registry_.by_id(robot_id);
  if (!link) {
    if (done) done(Outcome::kNoAnswer);
    return;
  }
  Pending p;
  p.robot_id = robot_id;
  p.msg = msg;
  p.type = std::visit([](const auto& m) { return std::decay_t<decltype(m)>::kType; }, msg);
  std::erase_if(pending_, [&](const Pending& q) { return q.robot_id == robot_id && q.type == p.type; });
  p.first_seq = udp_.send(link->endpoint, msg);
  p.next_ns = monotonic_ns() + kResendNs;
  p.tries = 1;
  p.done = std::move(done);
  pending_.push_back(std::move(p));
}

// ---------------------------------------------------------------- housekeeping

void Hub::housekeeping() {
  watch_store();
  const std::int64_t now = monotonic_ns();
  for (RobotLink* l : registry_.sweep(now)) {
    event(experiment_of(l->name), l->name, "lost");
    if (Experiment* e = running(); e && e->agent(l->name)) leader_lost(*e, l->name);
  }
  std::vector<Pending> failed;
  for (auto it = pending_.begin(); it != pending_.end();) {
    const RobotLink* link = registry_.by_id(it->robot_id);
    if (it->next_ns <= now && link) {
      if (it->tries >= kMaxTries) {
        failed.push_back(std::move(*it));
        it = pending_.erase(it);
        continue;
      }
      udp_.send(link->endpoint, it->msg);
      ++it->tries;
      it->next_ns = now + kResendNs;
    }
    ++it;
  }
  for (auto& f : failed)
    if (f.done) f.done(Outcome::kNoAnswer);
  if (Experiment* e = active()) {
    if (e->status() == ExperimentStatus::kRunning) restore_leaders(*e);
    bind_and_assign(*e);
    if (e->status() == ExperimentStatus::kCreated && e->auto_start() && e->all_assigned() &&
        store_policy_.recording()) {
      const ApiReply r = start_experiment(e->id());
      if (r.status != 200) event(e, "", "start_failed", r.body);
    }
  }
  house_timer_.expires_after(kHousekeeping);
  house_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (!ec) housekeeping();
  });
}

protocol::Assign Hub::make_assign(const Experiment& e, std::size_t i) const {
  const scenario::AgentSpec& a = e.scenario().agents[i];
  const scenario::Scenario& sc = e.scenario();
  const ExperimentAgent& ea = e.agents()[i];
  protocol::Assign m;
  m.experiment = static_cast<std::uint32_t>(e.id());
  m.agent.assign(a.id);
  const bool robot_leader = !a.follows_reference() && !ea.on_reference;
  if (robot_leader) {
    m.leader_is_robot = 1;
    const int li = sc.agent_index(a.leader);
    m.leader_id = e.agents()[static_cast<std::size_t>(li)].robot_id;
  }
  m.leader_name.assign(robot_leader ? a.leader : std::string("reference"));
  const control::FollowerConfig f = robot_leader ? a.follower : composed_follower(sc, i);
  m.lx_off = f.lx_off, m.ly_off = f.ly_off;
  m.ly_comp = static_cast<std::uint8_t>(f.ly_comp);
  m.ly_derivatives = f.ly_derivatives;
  m.Ke = f.gains.Ke, m.Kz = f.gains.Kz, m.L = f.gains.L;
  // Every narrowing below is within the parser's bounds (sim/scenario.h).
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

void Hub::bind_and_assign(Experiment& e) {
  auto& agents = e.agents();
  for (auto& a : agents) {
    const RobotLink* l = registry_.by_name(a.id);
    if (l && l->connected && a.robot_id != l->id) a.robot_id = l->id, a.assigned = false;
  }
  const auto& specs = e.scenario().agents;
  for (std::size_t i = 0; i < agents.size(); ++i) {
    ExperimentAgent& a = agents[i];
    if (a.robot_id == 0 || a.assigned || a.refused || a.assign_seq != 0) continue;
    if (!specs[i].follows_reference() &&
        agents[static_cast<std::size_t>(e.scenario().agent_index(specs[i].leader))].robot_id == 0)
      continue;  // its leader's daemon is not here yet
    a.assign_seq = 1;
    const int id = e.id();
    const std::string agent_id = a.id;
    send_reliable(a.robot_id, make_assign(e, i), [this, id, agent_id](Outcome o) {
      Experiment* ex = find(id);
      if (!ex) return;
      ExperimentAgent* ag = ex->agent(agent_id);
      if (!ag) return;
      const bool ok = o == Outcome::kOk;
      ag->assign_seq = 0;
      ag->assigned = ok;
      ag->refused = o == Outcome::kRefused;
      if (ag->refused) ag->refusal = protocol::to_string(ack_status_);
      if (o != Outcome::kNoAnswer)
        event(ex, agent_id, ok ? "assigned" : "refused",
              ok ? json() : json{{"command", "ASSIGN"}, {"reason", ag->refusal}});
      // A daemon that rejoins a running experiment starts again at once.
      if (ok && ex->status() == ExperimentStatus::kRunning)
        send_reliable(ag->robot_id, protocol::Start{static_cast<std::uint32_t>(id), ex->start_ns(),
                                                    ex->time_scale()});
    });
  }
}

// ---------------------------------------------------------------- lifecycle

Experiment* Hub::find(int id) {
  auto it = experiments_.find(id);
  return it == experiments_.end() ? nullptr : it->second.get();
}
const Experiment* Hub::find(int id) const {
  auto it = experiments_.find(id);
  return it == experiments_.end() ? nullptr : it->second.get();
}
Experiment* Hub::running() {
  Experiment* e = find(active_id_);
  return e && e->status() == ExperimentStatus::kRunning ? e : nullptr;
}
Experiment* Hub::active() {
  Experiment* e = find(active_id_);
  return e && !e->finished() ? e : nullptr;
}

void Hub::begin(Experiment& e, std::int64_t now) {
  const std::int64_t t0 = now + kStartLeadNs;
  e.mark_started(t0);
  record(db::StatusUpdate{e.id(), "running", unix_now(), 0, ""});
  record_agents(e);
  for (const auto& a : e.agents())
    send_reliable(a.robot_id, protocol::Start{static_cast<std::uint32_t>(e.id()), t0, e.time_scale()});
  event(&e, "", "started", {{"time_scale", e.time_scale()}, {"duration", e.scenario().duration}});
  stream_timer_.expires_at(asio::steady_timer::time_point(std::chrono::nanoseconds(t0)));
  const int id = e.id();
  stream_timer_.async_wait([this, id](const boost::system::error_code& ec) {
    if (!ec) stream(id);
  });
}

void Hub::stream(int id) {
  Experiment* e = find(id);
  if (!e || e->status() != ExperimentStatus::kRunning) return;
  const std::int64_t now = monotonic_ns();
  const double t = e->time_at(now);
  if (t >= e->scenario().duration) return end(*e, ExperimentStatus::kFinished, "duration");
  const control::ReferenceSample r = e->reference().sample(t);
  const control::LeaderInfo li = control::leader_from_reference(r);
  const protocol::Reference ref{static_cast<std::uint32_t>(id), t,
                                {r.p.x(), r.p.y()}, {r.dp.x(), r.dp.y()}, {r.ddp.x(), r.ddp.y()},
                                {r.d3p.x(), r.d3p.y()}, li.vd, li.omegad, li.vd_dot,
                                li.omegad_dot, li.vd_ddot, li.omegad_ddot};
  record(db::ReferenceRecord{id, ++reference_seq_, t, r.p.x(), r.p.y(), r.dp.x(), r.dp.y(),
                             r.ddp.x(), r.ddp.y(), li.vd, li.omegad});
  for (std::size_t i = 0; i < e->agents().size(); ++i) {
    if (!e->streams_reference(i)) continue;
    if (RobotLink* l = registry_.by_id(e->agents()[i].robot_id))
      l->latency.sent(udp_.send(l->endpoint, ref), now);
  }
  // Absolute deadlines: the stream does not drift with the handler's own latency.
  const double period_ns = 1e9 / (e->scenario().stream_rate * e->time_scale());
  const auto k = static_cast<std::int64_t>(std::floor((now - e->start_ns()) / period_ns)) + 1;
  stream_timer_.expires_at(asio::steady_timer::time_point(
      std::chrono::nanoseconds(e->start_ns() + static_cast<std::int64_t>(k * period_ns))));
  stream_timer_.async_wait([this, id](const boost::system::error_code& ec) {
    if (!ec) stream(id);
  });
}

void Hub::end(Experiment& e, ExperimentStatus status, const std::string& reason) {
  if (e.finished()) return;
  const bool was_running = e.status() == ExperimentStatus::kRunning;
  e.mark_ended(status, reason, monotonic_ns());
  if (was_running) stream_timer_.cancel();
  for (const auto& a : e.agents())
    if (a.robot_id && reason != "estop") send_reliable(a.robot_id, protocol::Stop{static_cast<std::uint32_t>(e.id())});
  for (const auto& a : e.agents())
    if (const RobotLink* l = registry_.by_id(a.robot_id); l && was_running)
      event(&e, a.id, "link",
            {{"loss_percent", l->loss_percent()}, {"sequence_gaps", l->gaps}, {"datagrams", l->received},
             {"rtt_ms", l->rtt_ns * 1e-6}, {"input_roundtrip_p50_us", l->latency.percentile_us(50)},
             {"input_roundtrip_p99_us", l->latency.percentile_us(99)}});
  event(&e, "", to_string(status), {{"reason", reason}, {"t", e.time_at(0)}});
  record(db::StatusUpdate{e.id(), to_string(status), 0, unix_now(), reason});
}

void Hub::shutdown(std::function<void()> done) {
  for (auto& [id, e] : experiments_)
    if (!e->finished()) end(*e, ExperimentStatus::kStopped, "server shutdown");
  shutdown_done_ = std::move(done);
  shutdown_deadline_ns_ = monotonic_ns() + 1'000'000'000;
  poll_shutdown();
}

// Waits (briefly) for the STOPs to be ACKed; never longer than about a second.
void Hub::poll_shutdown() {
  if (pending_.empty() || monotonic_ns() > shutdown_deadline_ns_) {
    house_timer_.cancel();
    stream_timer_.cancel();
    for (auto& [name, probe] : probes_) probe->cancel();
    probes_.clear();
    udp_.close();
    if (auto done = std::move(shutdown_done_)) done();
    return;
  }
  stream_timer_.expires_after(std::chrono::milliseconds(10));
  stream_timer_.async_wait([this](const boost::system::error_code&) { poll_shutdown(); });
}

// ---------------------------------------------------------------- API

ApiReply Hub::robots() const {
  const std::int64_t now = monotonic_ns();
  json list = json::array();
  for (const RobotLink* l : registry_.all()) list.push_back(to_json(*l, now));
  return {200, list};
}

ApiReply Hub::create_experiment(const std::string& text, bool auto_start) {
  try {
    return create_experiment(scenario::parse_scenario_text(text, "scenario"), auto_start, text);
  } catch (const scenario::ScenarioError& e) {
    return {400, {{"error", e.what()}, {"path", e.path()}, {"detail", e.detail()}}};
  }
}

ApiReply Hub::create_experiment(scenario::Scenario sc, bool auto_start, const std::string& text) {
  if (Experiment* r = running())
    return error(409, "experiment " + std::to_string(r->id()) + " is running; stop it first");
  db::ExperimentRecord rec;
  rec.name = sc.name;
  rec.kind = "live";
  rec.status = "created";
  rec.scenario = text.empty() ? sc.source_json.dump(2) : text;
  rec.software_version = kSoftwareVersion;
  rec.git_commit = kGitCommit;
  rec.created = unix_now();
  rec.duration = sc.duration;
  rec.time_scale = cfg_.time_scale;
  int id = next_id_++;
  if (cfg_.catalog) {
    try {
      id = static_cast<int>(cfg_.catalog->create_experiment(rec));
    } catch (const db::DbError& err) {
      return error(err.store_failed() ? 503 : 500, std::string("cannot record the experiment: ") + err.what());
    }
  }
  auto e = std::make_unique<Experiment>(id, std::move(sc), cfg_.time_scale, auto_start);
  event(e.get(), "", "created", {{"name", e->scenario().name}, {"agents", e->agents().size()}});
  experiments_[id] = std::move(e);
  active_id_ = id;
  bind_and_assign(*find(id));
  return {201, {{"id", id}}};
}

ApiReply Hub::start_experiment(int id) {
  Experiment* e = find(id);
  if (!e) return error(404, "no experiment " + std::to_string(id));
  if (e->status() == ExperimentStatus::kRunning) return {200, e->to_json(monotonic_ns())};
  if (e->finished())
    return error(409, "experiment " + std::to_string(id) + " is " + to_string(e->status()) +
                          "; create a new one to run it again");
  if (Experiment* r = running(); r && r != e)
    return error(409, "experiment " + std::to_string(r->id()) + " is running; stop it first");
  if (!store_policy_.recording())
    return {503, {{"error", "the store cannot record: " + cfg_.store->health().error}, {"store", store_json()}}};
  if (active_id_ != id) {  // an older created experiment: take the daemons back
    active_id_ = id;
    for (auto& a : e->agents()) a.assigned = false, a.robot_id = 0;
    bind_and_assign(*e);
  }
  for (const auto& a : e->agents())
    if (a.refused)
      return {409,
              {{"error", a.id + "'s daemon " + a.refusal +
                             "; create the experiment again with values it takes"},
               {"refused", a.id},
               {"reason", a.refusal}}};
  if (!e->all_assigned()) {
    std::string names;
    for (const auto& w : e->waiting_for()) names += (names.empty() ? "" : ", ") + w;
    return {409, {{"error", "waiting for robot daemons: " + names}, {"waiting_for", e->waiting_for()}}};
  }
  if (e->time_scale() != 1.0)
    for (const auto& a : e->agents())
      if (const RobotLink* l = registry_.by_id(a.robot_id); l && l->plant == protocol::PlantKind::kHardware)
        return error(409, "time scale " + std::to_string(e->time_scale()) +
                              " needs simulated plants, and " + a.id + " is hardware");
  begin(*e, monotonic_ns());
  return {200, e->to_json(monotonic_ns())};
}

ApiReply Hub::stop_experiment(int id) {
  Experiment* e = find(id);
  if (!e) return error(404, "no experiment " + std::to_string(id));
  if (e->finished())
    return error(409, "experiment " + std::to_string(id) + " is already " + to_string(e->status()));
  end(*e, ExperimentStatus::kStopped, "request");
  return {200, e->to_json(monotonic_ns())};
}

ApiReply Hub::experiment(int id) const {
  const Experiment* e = find(id);
  if (!e) return error(404, "no experiment " + std::to_string(id));
  const std::int64_t now = monotonic_ns();
  json j = e->to_json(now);
  j["store"] = store_json();
  for (auto& a : j["agents"]) {
    const RobotLink* l = registry_.by_id(a["robot_id"].get<std::uint32_t>());
    a["link"] = l ? (l->connected ? "connected" : "lost") : "absent";
    const ExperimentAgent* ea = e->agent_of_robot(a["robot_id"].get<std::uint32_t>());
    a["follows"] = ea && ea->on_reference ? "reference" : a["leader"];
    if (l && l->state && l->state->experiment == static_cast<std::uint32_t>(id)) {
      a["error"] = std::hypot(l->state->ex, l->state->ey);
      a["mode"] = protocol::to_string(l->state->mode);
    } else {
      a["error"] = nullptr;
      a["mode"] = nullptr;
    }
  }
  return {200, j};
}

json Hub::current_experiment() const {
  return find(active_id_) ? experiment(active_id_).body : json();
}

ApiReply Hub::experiments() const {
  json list = json::array();
  const std::int64_t now = monotonic_ns();
  for (auto it = experiments_.rbegin(); it != experiments_.rend(); ++it) {
    json j = it->second->to_json(now);
    j.erase("agents");
    j["agents"] = it->second->agents().size();
    list.push_back(j);
  }
  return {200, list};
}

}  // namespace testbed::server
