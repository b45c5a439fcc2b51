#include "server/hub.h"

#include <boost/asio/post.hpp>
#include <chrono>
#include <cstdio>

#include "protocol/clock.h"

namespace testbed::server {

namespace asio = boost::asio;
using asio::ip::udp;
using nlohmann::json;
using protocol::monotonic_ns;

namespace {
constexpr auto kHousekeeping = std::chrono::milliseconds(50);
constexpr std::int64_t kShutdownWaitNs = 1'000'000'000;

std::unique_ptr<Recorder> make_recorder(db::Writer* store) {
  if (store) return std::make_unique<DbRecorder>(*store);
  return std::make_unique<NullRecorder>();
}
}  // namespace

Hub::Hub(asio::io_context& io, HubConfig config)
    : io_(io),
      cfg_(std::move(config)),
      udp_(
          io, cfg_.udp,
          [this](const udp::endpoint& from, std::span<const std::uint8_t> d, std::int64_t now) {
            on_datagram(from, d, now);
          },
          [this] {
            UdpAuthConfig a = std::move(cfg_.auth);  // the endpoint holds the key
            a.verbose = a.verbose && cfg_.verbose;
            return a;
          }()),
      recorder_(make_recorder(cfg_.store)),
      core_(ControllerConfig{.time_scale = cfg_.time_scale,
                             .max_robots = cfg_.max_robots,
                             .first_experiment_id = cfg_.first_experiment_id},
            *recorder_),
      house_timer_(io),
      stream_timer_(io),
      shutdown_timer_(io) {}

void Hub::flush(Outputs out) {
  for (const Outgoing& d : out.datagrams) udp_.send(d);
  for (const json& e : out.events) {
    log(e);
    if (event_hook_) event_hook_(e);
  }
  if (out.probe) probe(*out.probe);
  arm_stream();
}

void Hub::start() {
  udp_.start();
  housekeeping();
}

// "testbed-server: experiment N: AGENT KIND DETAIL" on stderr, when verbose.
void Hub::log(const json& e) const {
  if (!cfg_.verbose) return;
  std::string line = "testbed-server: ";
  if (!e["experiment"].is_null())
    line += "experiment " + std::to_string(e["experiment"].get<int>()) + ": ";
  if (!e["agent"].is_null()) line += e["agent"].get<std::string>() + " ";
  line += e["kind"].get<std::string>();
  if (!e["detail"].empty()) line += " " + e["detail"].dump();
  std::fprintf(stderr, "%s\n", line.c_str());
}

json Hub::udp_report() const {
  const protocol::AuthCounts c = udp_.auth_counts();
  json auth = json::object();
  for (std::size_t i = 0; i < protocol::kAuthResults; ++i)
    auth[protocol::to_string(static_cast<protocol::AuthResult>(i))] = c.n[i];
  return {{"key", udp_.has_key()},
          {"sent", udp_.sent()},
          {"send_failures", udp_.send_failures()},
          {"rejected_datagrams", core_.rejected_datagrams()},
          {"auth", auth}};
}

void Hub::on_datagram(const udp::endpoint& from, std::span<const std::uint8_t> d,
                      std::int64_t now) {
  flush(core_.on_datagram(now, from, d));
}

// A HELLO with another secret than the name's: probes the old daemon's endpoint, then
// hands the verdict to the core, which answers the HELLO.
void Hub::probe(const ProbeRequest& r) {
  const std::string name = r.hello.name.str();
  auto done = [this, alive = std::weak_ptr<int>(alive_), r, name](OldDaemon v) {
    if (alive.expired()) return;
    probes_.erase(name);
    flush(core_.on_probe_result(monotonic_ns(), r, v));
  };
  probes_[name] = EndpointProbe::start(io_, r.old, std::move(done));
}

void Hub::housekeeping() {
  flush(core_.tick(monotonic_ns()));
  house_timer_.expires_after(kHousekeeping);
  house_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (!ec) housekeeping();
  });
}

void Hub::arm_stream() {
  const std::int64_t due = core_.next_stream_ns();
  if (due == stream_armed_ns_) return;
  stream_armed_ns_ = due;
  if (due == 0) return void(stream_timer_.cancel());
  stream_timer_.expires_at(asio::steady_timer::time_point(std::chrono::nanoseconds(due)));
  stream_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec) return;
    stream_armed_ns_ = 0;
    flush(core_.stream(monotonic_ns()));
  });
}

void Hub::shutdown(std::function<void()> done) {
  flush(core_.stop_all(monotonic_ns()));
  shutdown_done_ = std::move(done);
  shutdown_deadline_ns_ = monotonic_ns() + kShutdownWaitNs;
  poll_shutdown();
}

// Waits (briefly) for the STOPs to be ACKed; never longer than about a second.
void Hub::poll_shutdown() {
  if (core_.idle() || monotonic_ns() > shutdown_deadline_ns_) {
    house_timer_.cancel();
    stream_timer_.cancel();
    for (auto& [name, probe] : probes_) probe->cancel();
    probes_.clear();
    udp_.close();
    if (auto done = std::move(shutdown_done_)) done();
    return;
  }
  shutdown_timer_.expires_after(std::chrono::milliseconds(10));
  shutdown_timer_.async_wait([this](const boost::system::error_code&) { poll_shutdown(); });
}

// ---------------------------------------------------------------- commands

json Hub::robots() const { return core_.robots(monotonic_ns()); }

void Hub::create_experiment(const std::string& text, bool auto_start, Created done) {
  std::optional<scenario::Scenario> sc;
  try {
    sc = scenario::parse_scenario_text(text, "scenario");
  } catch (const scenario::ScenarioError& e) {
    return done({CommandStatus::kInvalid,
                 {{"error", e.what()}, {"path", e.path()}, {"detail", e.detail()}}});
  }
  create_experiment(std::move(*sc), auto_start, text, std::move(done));
}

// The catalog assigns the id (AUTOINCREMENT: ids and rows as testbed-sim's), by an insert
// on the workers; the core takes the experiment on the io thread once it is recorded. Should
// an experiment start meanwhile, the new one waits as an older created one.
void Hub::create_experiment(scenario::Scenario sc, bool auto_start, const std::string& text,
                            Created done) {
  if (CommandResult r = core_.can_create(); !r.ok()) return done(r);
  if (!cfg_.catalog) return add_created(core_.next_id(), std::move(sc), auto_start, done);
  db::ExperimentRecord rec = catalog_record(sc, text, core_.time_scale(), core_.wall_now());
  auto insert = [this, rec = std::move(rec)]() -> std::variant<std::int64_t, CommandResult> {
    try {
      const std::lock_guard lock(catalog_mu_);
      return cfg_.catalog->create_experiment(rec);
    } catch (const db::DbError& err) {
      return CommandResult{
          err.store_failed() ? CommandStatus::kStoreFailed : CommandStatus::kStoreError,
          {{"error", std::string("cannot record the experiment: ") + err.what()}}};
    }
  };
  auto finish = [this, sc = std::move(sc), auto_start,
                 done = std::move(done)](std::variant<std::int64_t, CommandResult> r) mutable {
    if (const auto* failed = std::get_if<CommandResult>(&r)) return done(*failed);
    add_created(std::get<std::int64_t>(r), std::move(sc), auto_start, done);
  };
  if (!cfg_.workers) return finish(insert());
  asio::post(*cfg_.workers, [this, alive = std::weak_ptr<int>(alive_), insert = std::move(insert),
                             finish = std::move(finish)]() mutable {
    auto r = insert();
    asio::post(io_, [alive, r = std::move(r), finish = std::move(finish)]() mutable {
      if (!alive.expired()) finish(std::move(r));
    });
  });
}

void Hub::add_created(std::int64_t id, scenario::Scenario sc, bool auto_start,
                      const Created& done) {
  Commanded c =
      core_.add_experiment(monotonic_ns(), static_cast<int>(id), std::move(sc), auto_start);
  flush(std::move(c.out));
  done(c.result);
}

CommandResult Hub::start_experiment(int id) {
  Commanded c = core_.start_experiment(monotonic_ns(), id);
  flush(std::move(c.out));
  return c.result;
}

CommandResult Hub::stop_experiment(int id) {
  Commanded c = core_.stop_experiment(monotonic_ns(), id);
  flush(std::move(c.out));
  return c.result;
}

CommandResult Hub::estop(const std::string& source) {
  Commanded c = core_.estop(monotonic_ns(), source);
  flush(std::move(c.out));
  return c.result;
}

CommandResult Hub::experiment(int id) const { return core_.experiment(monotonic_ns(), id); }
json Hub::experiments() const { return core_.experiments(monotonic_ns()); }
json Hub::snapshot() const { return core_.snapshot(monotonic_ns()); }
json Hub::current_experiment() const { return core_.current_experiment(monotonic_ns()); }

}  // namespace testbed::server
