#include "server/telemetry.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <iostream>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

#include "protocol/clock.h"
#include "server/http_server.h"

namespace testbed::server {

namespace asio = boost::asio;
using nlohmann::json;

namespace {

std::int64_t thread_cpu_ns() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

std::string dump_message(const json& message) {
  return message.dump(-1, ' ', false, json::error_handler_t::replace);
}

void TelemetryConfig::validate() const {
  auto bad = [](const std::string& what) {
    throw std::invalid_argument("TelemetryConfig: " + what);
  };
  if (!(rate_hz >= 1 && rate_hz <= 100))
    bad("rate_hz: expected 1..100 (got " + std::to_string(rate_hz) + ")");
  if (!(history_s > 0 && history_s <= 60))
    bad("history_s: expected (0, 60] (got " + std::to_string(history_s) + ")");
  if (history_max < 1) bad("history_max: expected >= 1");
  if (max_clients < 1) bad("max_clients: expected >= 1");
}

Telemetry::Telemetry(asio::io_context& io, TelemetryConfig config, SnapshotSource snapshot,
                     ExperimentSource experiment)
    : cfg_((config.validate(), config)),
      snapshot_(std::move(snapshot)),
      experiment_(std::move(experiment)),
      timer_(io),
      period_(std::llround(1e9 / cfg_.rate_hz)) {
  if (!snapshot_ || !experiment_) throw std::invalid_argument("Telemetry: both sources are needed");
  const double ticks = std::ceil(cfg_.rate_hz * cfg_.history_s);  // snapshots in history_s
  history_stride_ =
      std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(ticks / cfg_.history_max)));
  history_capacity_ =
      std::min(cfg_.history_max, static_cast<std::size_t>(std::ceil(ticks / history_stride_)));
}

// ---- latencies ----------------------------------------------------------------------

LatencyRing::LatencyRing(std::size_t capacity) {
  if (capacity < 1) throw std::invalid_argument("LatencyRing: capacity must be >= 1");
  values_.resize(capacity);
}

void LatencyRing::add(double us) { values_[count_++ % values_.size()] = us; }

LatencySummary LatencyRing::summary() const {
  LatencySummary s;
  s.count = count_;
  const std::size_t n = size();
  if (n == 0) return s;
  std::vector<double> v(values_.begin(), values_.begin() + static_cast<long>(n));
  auto rank = [&](double p) {  // nearest rank: ceil(p n / 100), 1-based
    const auto r = static_cast<std::size_t>(std::ceil(p / 100 * static_cast<double>(n)));
    const auto at = v.begin() + static_cast<long>(std::clamp<std::size_t>(r, 1, n) - 1);
    std::nth_element(v.begin(), at, v.end());
    return *at;
  };
  s.p50 = rank(50);
  s.p99 = rank(99);
  s.max = *std::max_element(v.begin(), v.end());
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(n);
  return s;
}

SnapshotLatency::SnapshotLatency(std::size_t state_capacity, std::size_t tick_capacity)
    : states_(state_capacity), ticks_(tick_capacity) {}

void SnapshotLatency::record(std::int64_t built_ns, std::span<const std::int64_t> arrivals_ns,
                             std::int64_t sent_ns) {
  for (const std::int64_t a : arrivals_ns)
    if (a > last_built_ns_) states_.add(static_cast<double>(sent_ns - a) / 1e3);
  ticks_.add(static_cast<double>(sent_ns - built_ns) / 1e3);
  last_built_ns_ = built_ns;
}

// ---- the clock ----------------------------------------------------------------------

void Telemetry::start() {
  if (weak_from_this().expired()) throw std::logic_error("Telemetry::start: own it by shared_ptr");
  if (stopped_) return;
  start_ = std::chrono::steady_clock::now();
  tick();
  schedule();
}

void Telemetry::schedule() {
  if (stopped_) return;  // stop() may have come from within tick()
  const auto k = (std::chrono::steady_clock::now() - start_) / period_ + 1;
  timer_.expires_at(start_ + k * period_);
  timer_.async_wait([weak = weak_from_this()](const boost::system::error_code& ec) {
    if (ec) return;
    if (auto self = weak.lock(); self && !self->stopped_) {
      self->tick();
      self->schedule();
    }
  });
}

void Telemetry::stop() {
  stopped_ = true;
  timer_.cancel();
  const auto sinks = std::exchange(sinks_, {});
  for (const auto& weak : sinks)
    if (auto sink = weak.lock()) sink->close();
}

// ---- messages -----------------------------------------------------------------------

void Telemetry::tick() {
  const std::int64_t built_ns = protocol::monotonic_ns(), cpu_ns = thread_cpu_ns();
  SharedMessage message;
  try {
    message = std::make_shared<const std::string>(dump_message(snapshot_()));
  } catch (const std::exception& e) {  // no exception leaves the timer's handler
    std::cerr << "telemetry: snapshot: " << e.what() << '\n';
    return;
  }
  arrivals_.clear();
  try {
    if (state_arrivals_) state_arrivals_(arrivals_);
  } catch (const std::exception& e) {  // the snapshot still goes out, unmeasured
    std::cerr << "telemetry: state arrivals: " << e.what() << '\n';
    arrivals_.clear();
  }
  if (stats_.snapshots++ % history_stride_ == 0) {
    history_.push_back(message);
    while (history_.size() > history_capacity_) history_.pop_front();
  }
  hello_.reset();
  broadcast(message, false);
  latency_.record(built_ns, arrivals_, protocol::monotonic_ns());
  tick_cpu_.add(static_cast<double>(thread_cpu_ns() - cpu_ns) / 1e3);
}

void Telemetry::publish_event(const json& event) {
  SharedMessage message;
  try {
    message = std::make_shared<const std::string>(dump_message(event));
  } catch (const std::exception& e) {
    std::cerr << "telemetry: event: " << e.what() << '\n';
    return;
  }
  ++stats_.events;
  hello_.reset();  // the experiment it carries may have changed
  broadcast(message, true);
}

SharedMessage Telemetry::hello() {
  if (hello_) return hello_;
  json experiment;
  try {
    experiment = experiment_();
  } catch (const std::exception& e) {
    std::cerr << "telemetry: experiment: " << e.what() << '\n';
  }
  // The history is already serialized: join it rather than parse and dump it again.
  std::string text = R"({"type":"hello","rate_hz":)" + json(cfg_.rate_hz).dump() +
                     R"(,"experiment":)" + dump_message(experiment) + R"(,"history":[)";
  std::size_t size = text.size() + 2;
  for (const auto& h : history_) size += h->size() + 1;
  text.reserve(size);
  for (std::size_t i = 0; i < history_.size(); ++i) {
    if (i) text += ',';
    text += *history_[i];
  }
  text += "]}";
  ++stats_.hellos;
  hello_ = std::make_shared<const std::string>(std::move(text));
  return hello_;
}

// A copy of the list: a sink may remove itself (or close) while it is being sent to.
void Telemetry::broadcast(const SharedMessage& message, bool is_event) {
  prune();
  const auto sinks = sinks_;
  for (const auto& weak : sinks)
    if (auto sink = weak.lock()) sink->send(message, is_event);
}

// ---- clients ------------------------------------------------------------------------

void Telemetry::prune() {
  std::erase_if(sinks_, [](const std::weak_ptr<TelemetrySink>& s) { return s.expired(); });
}

bool Telemetry::add(const std::shared_ptr<TelemetrySink>& sink) {
  if (!sink || full()) return false;
  sinks_.push_back(sink);
  sink->send(hello(), true);
  return true;
}

void Telemetry::remove(const TelemetrySink* sink) {
  std::erase_if(sinks_, [sink](const std::weak_ptr<TelemetrySink>& s) {
    const auto locked = s.lock();
    return !locked || locked.get() == sink;
  });
}

bool Telemetry::full() const { return stopped_ || clients() >= cfg_.max_clients; }

std::size_t Telemetry::clients() const {
  return static_cast<std::size_t>(
      std::count_if(sinks_.begin(), sinks_.end(),
                    [](const std::weak_ptr<TelemetrySink>& s) { return !s.expired(); }));
}

Telemetry::Stats Telemetry::stats() const {
  Stats s = stats_;
  s.dropped = 0;
  for (const auto& weak : sinks_)
    if (auto sink = weak.lock()) s.dropped += sink->dropped();
  s.clients = clients();
  return s;
}

// ---- GET /api/telemetry --------------------------------------------------------------

namespace {

json to_json(const LatencySummary& s) {
  return {{"p50", s.p50}, {"p99", s.p99}, {"max", s.max}, {"mean", s.mean}, {"count", s.count}};
}

}  // namespace

json telemetry_report(const Telemetry& telemetry) {
  const Telemetry::Stats s = telemetry.stats();
  return {{"rate_hz", telemetry.config().rate_hz},
          {"clients", s.clients},
          {"snapshots", s.snapshots},
          {"events", s.events},
          {"hellos", s.hellos},
          {"dropped", s.dropped},
          {"state_to_snapshot_us", to_json(telemetry.latency().state_to_snapshot())},
          {"tick_us", to_json(telemetry.latency().tick())},
          {"tick_cpu_us", to_json(telemetry.tick_cpu())}};
}

void add_telemetry_routes(Router& router, const std::shared_ptr<Telemetry>& telemetry,
                          Telemetry::StateArrivals arrivals) {
  if (!telemetry) throw std::invalid_argument("add_telemetry_routes: no telemetry");
  telemetry->set_state_arrivals(std::move(arrivals));
  router.add("GET", "/api/telemetry", [weak = std::weak_ptr(telemetry)](const HttpRequest&) {
    const auto t = weak.lock();
    return t ? json_response(200, telemetry_report(*t))
             : json_error(503, "the telemetry feed has stopped");
  });
}

}  // namespace testbed::server
