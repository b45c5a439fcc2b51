#include "server/robot_registry.h"

#include <algorithm>
#include <cmath>

#include "protocol/robot_params.h"
#include "scenario/config_json.h"

namespace testbed::server {

void InputLatency::sent(std::uint32_t seq, std::int64_t ns) { sent_[seq % kSent] = {seq, ns}; }

void InputLatency::used(std::uint32_t seq, std::int64_t ns) {
  if (seq == 0 || seq == last_used_) return;
  last_used_ = seq;
  auto& [s, t] = sent_[seq % kSent];
  if (s != seq) return;
  s = 0;  // only the first STATE that used it counts (not a reordered later one)
  samples_[n_ % kSamples] = static_cast<double>(ns - t) / 1e3;
  ++n_;
}

double InputLatency::percentile_us(double p) const {
  const std::size_t n = std::min(n_, kSamples);
  if (n == 0) return 0;
  std::vector<double> v(samples_.begin(), samples_.begin() + static_cast<long>(n));
  const auto k = static_cast<std::size_t>(std::min<double>(n - 1, std::floor(p / 100.0 * n)));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

double RobotLink::loss_percent() const {
  if (received == 0) return 0;
  const double expected = static_cast<double>(max_seq - first_seq) + 1;
  return std::max(0.0, 100.0 * (1.0 - static_cast<double>(received) / expected));
}

RobotLink::Arrival RobotLink::arrive(std::uint32_t seq) {
  if (received == 0 || seq + 1000 < first_seq) {  // first datagram, or a restarted sender
    reset_sequence();
    first_seq = max_seq = seq;
    received = 1;
    window = 1;
    return Arrival::kNewest;
  }
  if (seq > max_seq) {
    ++received;
    gaps += seq - max_seq - 1;
    const std::uint32_t shift = seq - max_seq;
    window = shift >= 64 ? 1 : (window << shift) | 1;
    max_seq = seq;
    return Arrival::kNewest;
  }
  ++late;
  const std::uint32_t back = max_seq - seq;
  if (back < 64 && ((window >> back) & 1)) {
    ++duplicates;
    return Arrival::kDuplicate;
  }
  ++received;
  if (back < 64) window |= std::uint64_t{1} << back;
  if (gaps > 0) --gaps;  // it fills a hole counted when a newer one overtook it
  return Arrival::kLate;
}

void RobotLink::reset_sequence() {
  first_seq = max_seq = 0;
  received = gaps = late = duplicates = 0;
  window = 0;
}

RobotRegistry::HelloResult RobotRegistry::hello(const protocol::Hello& h,
                                                const boost::asio::ip::udp::endpoint& from,
                                                std::int64_t now_ns, RobotLink*& link, OldDaemon old) {
  const std::string name = h.name.str();
  RobotLink* l = by_name(name);
  HelloResult result = HelloResult::kBack;
  if (l && l->secret != h.secret) {
    if (old == OldDaemon::kUnknown) return HelloResult::kUnproven;
    if (old == OldDaemon::kAlive) return HelloResult::kNameInUse;
    result = HelloResult::kRestarted;
  }
  if (!l) {
    if (links_.size() >= max_) return HelloResult::kFull;
    const std::uint32_t id = next_id_++;
    l = &links_[id];
    l->id = id;
    l->name = name;
    result = HelloResult::kNew;
  }
  if (l->endpoint != from || !l->connected || result != HelloResult::kBack) {
    l->joined_ns = now_ns;
    l->reset_sequence();
  }
  l->secret = h.secret;
  l->endpoint = from;
  l->plant = h.plant;
  l->params = protocol::from_wire(h.params);
  l->connected = true;
  l->last_seen_ns = now_ns;
  link = l;
  return result;
}

RobotLink* RobotRegistry::by_id(std::uint32_t id) {
  auto it = links_.find(id);
  return it == links_.end() ? nullptr : &it->second;
}
const RobotLink* RobotRegistry::by_id(std::uint32_t id) const {
  auto it = links_.find(id);
  return it == links_.end() ? nullptr : &it->second;
}
RobotLink* RobotRegistry::by_name(const std::string& name) {
  for (auto& [id, l] : links_)
    if (l.name == name) return &l;
  return nullptr;
}
const RobotLink* RobotRegistry::by_name(const std::string& name) const {
  for (const auto& [id, l] : links_)
    if (l.name == name) return &l;
  return nullptr;
}

std::vector<RobotLink*> RobotRegistry::sweep(std::int64_t now_ns) {
  std::vector<RobotLink*> lost;
  for (auto& [id, l] : links_)
    if (l.connected && now_ns - l.last_seen_ns > kLostAfterNs) {
      l.connected = false;
      lost.push_back(&l);
    }
  return lost;
}

std::vector<const RobotLink*> RobotRegistry::all() const {
  std::vector<const RobotLink*> v;
  for (const auto& [id, l] : links_) v.push_back(&l);
  return v;
}
std::vector<RobotLink*> RobotRegistry::all() {
  std::vector<RobotLink*> v;
  for (auto& [id, l] : links_) v.push_back(&l);
  return v;
}

nlohmann::json to_json(const RobotLink& l, std::int64_t now_ns) {
  nlohmann::json j = {
      {"id", l.id},
      {"name", l.name},
      {"plant", protocol::to_string(l.plant)},
      {"endpoint", l.endpoint.address().to_string() + ":" + std::to_string(l.endpoint.port())},
      {"link", l.connected ? "connected" : "lost"},
      {"last_seen_s", (now_ns - l.last_seen_ns) * 1e-9},
      {"rtt_ms", l.rtt_ns * 1e-6},
      {"clock_offset_ms", l.clock_offset_ns * 1e-6},
      {"loss_percent", l.loss_percent()},
      {"datagrams", l.received},
      {"sequence_gaps", l.gaps},
      {"late_datagrams", l.late},
      {"duplicate_datagrams", l.duplicates},
      {"states", l.states},
      {"input_roundtrip_us",
       {{"p50", l.latency.percentile_us(50)},
        {"p99", l.latency.percentile_us(99)},
        {"count", l.latency.count()}}},
      {"params", scenario::to_json(l.params)},
      {"state", nullptr}};
  if (l.state) {
    const protocol::State& s = *l.state;
    nlohmann::json st = {{"experiment", s.experiment},
                         {"t", s.t},
                         {"mode", protocol::to_string(s.mode)},
                         {"stop_reason", protocol::to_string(s.stop_reason)},
                         {"x", s.x}, {"y", s.y}, {"theta", s.theta},
                         {"v", s.v}, {"omega", s.omega},
                         {"e", {s.ex, s.ey}}, {"error", std::hypot(s.ex, s.ey)},
                         {"u1", s.u1}, {"u2", s.u2}, {"tau_r", s.tau_r}, {"tau_l", s.tau_l},
                         {"input_seq", s.input_seq}, {"input_age", s.input_age},
                         {"overruns", s.overruns}, {"ticks", s.ticks},
                         {"exec_time_max_us", s.exec_time_max_us}};
    if (s.has_true_pose) st["true_pose"] = {s.true_x, s.true_y, s.true_theta};
    j["state"] = st;
  }
  return j;
}

}  // namespace testbed::server
