#include "robot_client/daemon.h"

#include <sys/random.h>
#include <sys/socket.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <stdexcept>

#include "protocol/clock.h"
#include "protocol/robot_params.h"

namespace testbed::robot {

namespace asio = boost::asio;
using asio::ip::udp;
using protocol::monotonic_ns;

namespace {

constexpr auto kTick = std::chrono::milliseconds(100);  // HELLO / PING cadence (wall)
constexpr std::int64_t kServerSilenceNs = 1'500'000'000;  // no PONG this long: HELLO again
// The loop this far behind its next tick (wall time) resynchronises the agent instead of
// catching up tick by tick: shorter stalls (a busy machine) are caught up, as the plant
// would have moved on.
constexpr std::int64_t kResyncNs = 500'000'000;
constexpr std::int64_t kTickNs = 100'000'000, kSilentHelloNs = 500'000'000;

// 16 bytes from the kernel's random source: this process's secret.
protocol::Secret draw_secret() {
  protocol::Secret s{};
  std::size_t got = 0;
  while (got < s.size()) {
    const ssize_t n = ::getrandom(s.data() + got, s.size() - got, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw std::runtime_error(std::string("getrandom: ") + std::strerror(errno));
    got += static_cast<std::size_t>(n);
  }
  return s;
}

void sleep_until(std::int64_t deadline_ns) {
  timespec ts{static_cast<time_t>(deadline_ns / 1'000'000'000),
              static_cast<long>(deadline_ns % 1'000'000'000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

// Zero torque once per control period until `deadline`, then sleeps to it: a motor board's
// command watchdog stays fed while the loop waits for an experiment's time 0. `each` runs
// every period too (an operator's ESTOP is taken and ACKed meanwhile).
template <class Each>
void hold_until(Drive& drive, std::int64_t deadline, std::int64_t period, Each each) {
  for (std::int64_t t = monotonic_ns() + period; t < deadline; t += period) {
    sleep_until(t);
    drive.apply({});
    each();
  }
  sleep_until(deadline);
}

}  // namespace

RobotDaemon::RobotDaemon(asio::io_context& io, DaemonConfig config, std::unique_ptr<SimDrive> drive)
    : RobotDaemon(io, std::move(config), nullptr, drive.get()) {
  drive_ = std::move(drive);
}

RobotDaemon::RobotDaemon(asio::io_context& io, DaemonConfig config, std::unique_ptr<Drive> drive,
                         Simulation* simulation)
    : io_(io),
      cfg_(std::move(config)),
      drive_(std::move(drive)),
      simulation_(simulation),
      channel_(std::move(cfg_.key), cfg_.replay),
      socket_(io),
      timer_(io),
      secret_(draw_secret()) {
  cfg_.key.reset();  // the signer and the verifier hold it
  socket_.open(cfg_.server.protocol());
  const udp::endpoint local(cfg_.server.address().is_loopback() && cfg_.server.address().is_v4()
                                ? asio::ip::address(asio::ip::address_v4::loopback())
                                : asio::ip::address(),
                            cfg_.port);
  boost::system::error_code ec;
  if (socket_.bind(local, ec); ec)
    throw std::runtime_error("cannot bind UDP " + local.address().to_string() + ":" +
                             std::to_string(cfg_.port) + ": " + ec.message());
  socket_.non_blocking(true);
  port_ = socket_.local_endpoint().port();
}

RobotDaemon::~RobotDaemon() { stop(); }

void RobotDaemon::log(const std::string& line) const {
  if (cfg_.verbose) std::fprintf(stderr, "testbed-robot %s: %s\n", cfg_.name.c_str(), line.c_str());
}

template <class M>
void RobotDaemon::send(const M& msg) {
  std::array<std::uint8_t, protocol::kMaxDatagram> buf{};
  // Numbered and sent under one lock: the control thread sends too, and a datagram
  // numbered first but sent second reached the server as a gap and a late one.
  const std::lock_guard lock(send_mutex_);
  const auto sealed = channel_.seal(robot_id_.load(), msg, buf, monotonic_ns(), cfg_.wall_clock());
  boost::system::error_code ec;
  if (!sealed.bytes.empty())
    socket_.send_to(asio::buffer(sealed.bytes.data(), sealed.bytes.size()), cfg_.server, 0, ec);
}

void RobotDaemon::start() {
  log("UDP port " + std::to_string(port_) +
      " (an ESTOP reaches it here: testbed-estop --robot HOST:" + std::to_string(port_) + ")");
  running_ = true;
  control_ = std::thread([this] { control_loop(); });
  receive();
  send_hello();
  arm_timer();
}

void RobotDaemon::stop() {
  if (!running_.exchange(false)) return;
  if (control_.joinable()) control_.join();  // its last act is zero torque
  log("stopped; datagrams in " + std::to_string(counters_.datagrams_in.load()) + ", rejected " +
      std::to_string(counters_.rejected.load()) + ", stale " +
      std::to_string(counters_.stale.load()) + ", duplicates " +
      std::to_string(counters_.duplicates.load()) + "; auth " + auth_text());
  asio::post(io_, [this] {
    boost::system::error_code ec;
    timer_.cancel();
    socket_.close(ec);
  });
}

void RobotDaemon::send_hello() {
  protocol::Hello h;
  h.name.assign(cfg_.name);
  h.plant = cfg_.plant;
  h.params = protocol::to_wire(cfg_.defaults.params);
  h.control_rate = static_cast<std::uint16_t>(cfg_.defaults.control_rate);
  h.report_rate = static_cast<std::uint16_t>(cfg_.defaults.report_rate);
  h.secret = secret_;
  send(h);
}

void RobotDaemon::send_ping() { send(protocol::Ping{++ping_id_}); }

void RobotDaemon::arm_timer() {
  timer_.expires_after(kTick);
  timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || !running_) return;
    const std::int64_t now = monotonic_ns();
    const bool silent = welcomed() && now - last_pong_ns_ > kServerSilenceNs;
    if (silent && !told_silent_) told_silent_ = true, log("server silent: saying HELLO again");
    if ((!welcomed() || silent) && hello_.due(now)) {
      send_hello();
      hello_.sent(now, silent ? kSilentHelloNs : kTickNs);
    }
    send_ping();
    if (const std::uint8_t m = mode_.load(); m != logged_mode_) {
      logged_mode_ = m;
      const auto mode = static_cast<protocol::Mode>(m);
      const auto why = static_cast<protocol::StopReason>(stop_reason_.load());
      log(std::string("mode ") + protocol::to_string(mode) +
          (mode == protocol::Mode::kStopped || mode == protocol::Mode::kEstopped
               ? std::string(" (") + protocol::to_string(why) + ")"
               : std::string()));
    }
    if (const unsigned r = resyncs_.load(std::memory_order_relaxed); r != logged_resyncs_) {
      logged_resyncs_ = r;
      log("the control loop fell more than " + std::to_string(kResyncNs / 1'000'000) +
          " ms behind (a stall): resynchronised to the experiment's time (" + std::to_string(r) +
          " so far)");
    }
    unsigned version = 0;
    const DriveNote note = drive_note_.load(&version);
    if (version != logged_note_) {
      logged_note_ = version;
      const std::string why = note.reason.data();
      log(!note.fault                           ? std::string("drive ok")
          : why.rfind("control law:", 0) == 0 ? "fault: " + why + "; zero torque until the next ASSIGN"
                                              : "drive fault: " + why);
    }
    arm_timer();
  });
}

void RobotDaemon::receive() {
  socket_.async_receive_from(asio::buffer(rx_), rx_from_,
                             [this](const boost::system::error_code& ec, std::size_t n) {
                               if (ec == asio::error::operation_aborted || !socket_.is_open()) return;
                               if (!ec) on_datagram(n);
                               receive();
                             });
}

std::string RobotDaemon::auth_text() const {
  const protocol::AuthCounts c = channel_.counts();
  std::string s = channel_.has_key() ? "(key)" : "(no key)";
  for (std::size_t i = 0; i < protocol::kAuthResults; ++i)
    s += std::string(" ") + protocol::to_string(static_cast<protocol::AuthResult>(i)) + " " +
         std::to_string(c.n[i]);
  return s;
}

bool RobotDaemon::authentic(std::size_t n, std::size_t& payload) {
  const protocol::SealedChannel::Opened v = channel_.open({rx_.data(), n}, cfg_.wall_clock());
  payload = v.payload.size();
  if (v.ok()) return true;
  if (!v.first_mismatch) return false;
  if (v.result == protocol::AuthResult::kNoKey) {
    log("a signed datagram dropped: this daemon has no --key (every signed one is dropped and "
        "counted as no_key)");
  } else if (v.result == protocol::AuthResult::kUnsigned) {
    log("an unsigned datagram dropped: this daemon has a --key (every unsigned one is dropped and "
        "counted as unsigned)");
  }
  return false;
}

void RobotDaemon::on_datagram(std::size_t n) {
  const std::int64_t now = monotonic_ns();
  ++counters_.datagrams_in;
  // Authentication first: what fails never reaches anything else, whoever sent it.
  std::size_t payload = 0;
  if (!authentic(n, payload)) return;
  const protocol::Decoded d = protocol::decode({rx_.data(), payload});
  if (d.ok() && d.header.sender == protocol::kOperatorId) return on_operator(d);
  if (rx_from_ != cfg_.server) return ++counters_.rejected, void();
  if (!d.ok() || d.header.sender != protocol::kServerId) return ++counters_.rejected, void();
  const std::uint32_t seq = d.header.seq;
  auto command = [&](Command c) {
    if (const Freshness f = commands_seen_.take(seq); f != Freshness::kFresh)
      return ++(f == Freshness::kDuplicate ? counters_.duplicates : counters_.stale), void();
    c.seq = seq;
    if (!commands_.push(c)) ++counters_.rejected;
  };
  std::visit(
      [&](const auto& m) {
        using M = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<M, protocol::Welcome>) {
          if (m.status != protocol::WelcomeStatus::kOk) {
            if (const auto line = hello_.refused(m.status, now)) log(*line);
            return;
          }
          if (robot_id_.exchange(m.robot_id) != m.robot_id) log("welcomed as robot " + std::to_string(m.robot_id));
          if (const auto line = hello_.welcomed(now)) log(*line);
          told_silent_ = false;
          commands_seen_.forget_sequence();  // a restarted server numbers from 1 again
          inputs_seen_.forget_sequence();
          last_pong_ns_ = now;
        } else if constexpr (std::is_same_v<M, protocol::Assign>) {
          command({.kind = CommandKind::kAssign, .assign = m, .start = {}, .experiment = m.experiment, .seq = 0});
        } else if constexpr (std::is_same_v<M, protocol::Start>) {
          command({.kind = CommandKind::kStart, .assign = {}, .start = m, .experiment = m.experiment, .seq = 0});
        } else if constexpr (std::is_same_v<M, protocol::Stop>) {
          command({.kind = CommandKind::kStop, .assign = {}, .start = {}, .experiment = m.experiment, .seq = 0});
        } else if constexpr (std::is_same_v<M, protocol::Estop>) {
          command({.kind = CommandKind::kEstop, .assign = {}, .start = {}, .experiment = 0, .seq = 0});
        } else if constexpr (std::is_same_v<M, protocol::Reference> ||
                             std::is_same_v<M, protocol::LeaderState>) {
          InputSample in;
          in.seq = seq;
          in.arrival_ns = now;
          in.experiment = m.experiment;
          if constexpr (std::is_same_v<M, protocol::Reference>) {
            in.kind = InputKind::kReference;
            in.reference = m;
          } else {
            in.kind = InputKind::kLeader;
            in.leader = m;
          }
          // Never use older data than we have: stale, duplicated and reordered datagrams
          // are recognised by their sequence number and time stamp.
          if (const Freshness f = inputs_seen_.take(in); f != Freshness::kFresh)
            return ++(f == Freshness::kDuplicate ? counters_.duplicates : counters_.stale), void();
          (in.kind == InputKind::kLeader ? leader_ : reference_).store(in);
          if (in.kind == InputKind::kLeader) {  // under the lock: no wakeup lost (await_leader)
            const std::lock_guard<std::mutex> lock(leader_mx_);
            leader_cv_.notify_one();
          }
        } else if constexpr (std::is_same_v<M, protocol::Pong>) {
          clock_.add(m.ping_send_ns, m.ping_recv_ns, d.header.send_time_ns, now);
          rtt_ns_ = clock_.rtt_ns();
          offset_ns_ = clock_.offset_ns();
          last_pong_ns_ = now;
          told_silent_ = false;
        } else {
          ++counters_.rejected;  // not for a daemon
        }
      },
      d.message);
}

void RobotDaemon::on_operator(const protocol::Decoded& d) {
  if (!std::holds_alternative<protocol::Estop>(d.message)) return ++counters_.rejected, void();
  OperatorEstop e;
  e.seq = d.header.seq;
  e.addr_len = static_cast<socklen_t>(std::min<std::size_t>(rx_from_.size(), sizeof e.addr));
  std::memcpy(&e.addr, rx_from_.data(), e.addr_len);
  if (!operator_estops_.push(e)) return ++counters_.rejected, void();
  ++counters_.operator_estops;
  log("ESTOP from an operator at " + rx_from_.address().to_string() + ":" +
      std::to_string(rx_from_.port()));
}

void RobotDaemon::publish_drive(const RobotAgent& agent, DriveNote& last) {
  const bool law = agent.law_fault();
  const DriveStatus status = agent.drive_status();
  if (law == last.law && status == last.status) return;  // the words only on a change
  const std::string why = law                          ? agent.law_fault_reason()
                          : status != DriveStatus::kOk ? agent.drive_fault_reason()
                                                       : std::string();
  last.fault = law || status != DriveStatus::kOk;
  last.law = law;
  last.status = status;
  last.faults = agent.drive_faults();
  last.reason.fill(0);
  std::strncpy(last.reason.data(), why.c_str(), last.reason.size() - 1);
  drive_note_.store(last);
}

InputSample RobotDaemon::await_leader(const RobotAgent& agent, std::int64_t deadline_ns) {
  auto newest = [&] { return leader_.load(); };
  auto waiting = [&] {
    return running_ && awaits_leader_tick(newest(), agent.experiment(), agent.time(),
                                          agent.control_rate());
  };
  if (agent.started() && waiting()) {
    std::unique_lock<std::mutex> lock(leader_mx_);
    leader_cv_.wait_until(lock,
                          std::chrono::steady_clock::time_point(std::chrono::nanoseconds(deadline_ns)),
                          [&] { return !waiting(); });
  }
  return newest();
}

void RobotDaemon::control_loop() {
  RobotAgent agent(cfg_.defaults, *drive_, simulation_);
  std::int64_t period = 1'000'000'000 / agent.control_rate();
  std::int64_t next = monotonic_ns();
  const int fd = socket_.native_handle();
  const auto server = cfg_.server;
  std::array<std::uint8_t, protocol::kMaxDatagram> buf{};
  DriveNote note;
  auto send_to = [&](const protocol::Message& msg, const sockaddr* to, socklen_t to_len) {
    const std::lock_guard lock(send_mutex_);  // held for microseconds, as in send()
    const auto sealed =
        channel_.seal(robot_id_.load(), msg, buf, monotonic_ns(), cfg_.wall_clock());
    if (sealed.bytes.empty() ||
        ::sendto(fd, sealed.bytes.data(), sealed.bytes.size(), MSG_DONTWAIT, to, to_len) < 0)
      ++counters_.reports_dropped;
  };
  auto send_now = [&](const protocol::Message& msg) { send_to(msg, server.data(), server.size()); };
  auto take_operator_estops = [&] {
    while (auto o = operator_estops_.pop()) {
      Command c;
      c.kind = CommandKind::kEstop;
      c.now_ns = monotonic_ns();
      agent.handle(c);
      drive_->apply({});
      send_to(protocol::Ack{protocol::MsgType::kEstop, o->seq, protocol::AckStatus::kOk},
              reinterpret_cast<const sockaddr*>(&o->addr), o->addr_len);
    }
  };
  while (running_) {
    take_operator_estops();  // before anything else this tick
    while (auto c = commands_.pop()) {
      c->now_ns = monotonic_ns();
      const bool ok = agent.handle(*c);
      const auto type = c->kind == CommandKind::kAssign  ? protocol::MsgType::kAssign
                        : c->kind == CommandKind::kStart ? protocol::MsgType::kStart
                        : c->kind == CommandKind::kStop  ? protocol::MsgType::kStop
                                                         : protocol::MsgType::kEstop;
      send_now(protocol::Ack{type, c->seq, ok ? protocol::AckStatus::kOk : agent.refusal()});
      if (!ok)
        log(std::string(protocol::to_string(type)) + " " + protocol::to_string(agent.refusal()));
      period = static_cast<std::int64_t>(1e9 / (agent.control_rate() * agent.time_scale()));
      if (ok && c->kind == CommandKind::kStart) {
        next = agent.tick_deadline_ns();  // tick 0 at experiment time 0, or the tick due now
        hold_until(*drive_, next, period, take_operator_estops);
      }
    }
    agent.set_clock(rtt_ns_.load(), offset_ns_.load());
    // A time jump (this process stopped, the machine stalled): on to the tick due now.
    const std::int64_t now = monotonic_ns();
    const bool resynced =
        agent.started() && now - agent.tick_deadline_ns() > kResyncNs && agent.resync(now);
    if (resynced) resyncs_.fetch_add(1, std::memory_order_relaxed);  // logged by the timer
    // A follower of a robot computes its tick on its leader's state of the same tick, as
    // offline (docs/control.md, Finding 5): it waits for it, kLeaderWait periods at most.
    const InputSample in =
        agent.follows_robot()
            ? await_leader(agent, next + static_cast<std::int64_t>(kLeaderWait * period))
            : reference_.load();
    const std::int64_t t0 = monotonic_ns();
    const TickOutput out = agent.tick(in);
    drive_->apply(out.tau);
    if (out.report_due) send_now(out.state);
    publish_drive(agent, note);
    mode_.store(static_cast<std::uint8_t>(agent.reported_mode()), std::memory_order_relaxed);
    stop_reason_.store(static_cast<std::uint8_t>(agent.stop_reason()), std::memory_order_relaxed);
    const std::int64_t t1 = monotonic_ns();
    agent.note_exec_time(static_cast<double>(t1 - t0) / 1e3);
    next = resynced ? agent.tick_deadline_ns() : next + period;
    // Ticks stay on the server's clock: t = 0 moves as the offset estimate improves (a few
    // PINGs at START can be 20 ms off over a slow link, 0.2 s of experiment time at time
    // scale 10); the deadline follows by at most a tenth of a period per tick.
    if (agent.started())
      next += std::clamp(agent.tick_deadline_ns() - next, -period / 10, period / 10);
    if (t1 > next) {
      agent.count_overrun();
      if (t1 - next > 500'000'000) next = t1;  // far behind (a stall): resume from now
    }
    sleep_until(next);
  }
  drive_->apply({});
}

}  // namespace testbed::robot
