#include "sim/outputs.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "control/odometry.h"

namespace testbed::sim {
namespace {

void append_number(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 17);
  out.append(buf, r.ptr);
}

}  // namespace

void append_csv_row(std::string& out, const std::string& agent_id, const AgentTick& k) {
  const double values[] = {k.state.x,     k.state.y,       k.state.theta, k.state.v,
                           k.state.omega, k.out.e.x(),     k.out.e.y(),   k.out.u.u1,
                           k.out.u.u2,    k.out.tau.right, k.out.tau.left};
  append_number(out, k.t);
  out += ',';
  out += agent_id;
  for (double v : values) {
    out += ',';
    append_number(out, v);
  }
  out += '\n';
}

CsvSampleWriter::CsvSampleWriter(const std::string& path, const scenario::Scenario& sc)
    : sc_(sc), path_(path), f_(std::fopen(path.c_str(), "wb")) {
  if (!f_) throw std::runtime_error(path + ": cannot write: " + std::strerror(errno));
  buf_.reserve(1 << 20);
  buf_ += kSamplesCsvHeader;
  buf_ += '\n';
}

CsvSampleWriter::~CsvSampleWriter() {
  if (f_) std::fclose(f_);
}

void CsvSampleWriter::write(const AgentTick& tick) {
  append_csv_row(buf_, sc_.agents[tick.agent].id, tick);
  if (buf_.size() > (1 << 20) - 512) flush();
}

void CsvSampleWriter::flush() {
  if (!buf_.empty() && std::fwrite(buf_.data(), 1, buf_.size(), f_) != buf_.size())
    throw std::runtime_error(path_ + ": write failed: " + std::strerror(errno));
  buf_.clear();
}

void CsvSampleWriter::close() {
  flush();
  const int rc = std::fclose(f_);
  f_ = nullptr;
  if (rc != 0) throw std::runtime_error(path_ + ": write failed: " + std::strerror(errno));
}

nlohmann::json make_summary(const scenario::Scenario& sc, const std::vector<AgentStats>& stats) {
  nlohmann::json agents = nlohmann::json::array();
  for (std::size_t i = 0; i < sc.agents.size(); ++i) {
    const scenario::AgentSpec& a = sc.agents[i];
    const AgentStats& s = stats[i];
    nlohmann::json j = {{"id", a.id},
                        {"leader", a.leader},
                        {"final_error", s.final_error},
                        {"rms_error_second_half", s.rms_error_2nd_half},
                        {"max_error_second_half", s.max_error_2nd_half},
                        {"max_torque", s.max_torque},
                        {"time_at_torque_limit", s.time_at_torque_limit},
                        {"last_time_error_above_0_05", s.last_above_005}};
    if (a.odometry) {
      const int n = a.odometry->fix_every;
      const auto& g = a.follower.gains;
      nlohmann::json odo = {{"fix_every", n},
                            {"zeta", a.odometry->encoder.zeta},
                            {"max_z_second_half", s.max_z_2nd_half},
                            {"omega_max", s.max_abs_omega},
                            {"gamma_prime", kTheorem2GammaPrime},
                            {"max_estimate_error", s.max_estimate_error}};
      if (n > 0) {
        const double bound = control::theorem2_bound(g.Ke, g.Kz, n, a.odometry->encoder.zeta,
                                                     s.max_abs_omega, kTheorem2GammaPrime);
        odo["theorem2_bound"] = bound;
        odo["within_bound"] = s.max_z_2nd_half <= bound;
      } else {
        odo["theorem2_bound"] = nullptr;  // no absolute fix: no ultimate bound
      }
      j["odometry"] = odo;
    }
    agents.push_back(j);
  }
  return {{"scenario", sc.name},
          {"duration", sc.duration},
          {"control_rate", sc.control_rate},
          {"log_rate", sc.log_rate},
          {"agents", agents}};
}

PlotCollector::PlotCollector(const scenario::Scenario& sc, const control::Trajectory& reference,
                             std::size_t capacity)
    : ref_(reference),
      title_(sc.name),
      reference_(capacity ? capacity : plot_series_capacity(sc.agents.size()),
                 snapshot_times(0, last_log_time(sc), PlotData{}.snapshots)) {
  for (const scenario::AgentSpec& a : sc.agents) {
    ids_.emplace_back(a.id, a.leader);
    agents_.push_back(reference_);  // same capacity and snapshot instants, empty
  }
}

void PlotCollector::add(const AgentTick& k) {
  if (k.t != last_ref_t_) {
    const auto r = ref_.sample(k.t);
    reference_.add({k.t, r.p.x(), r.p.y(), std::atan2(r.dp.y(), r.dp.x()), 0.0});
    last_ref_t_ = k.t;
  }
  agents_[k.agent].add({k.t, k.state.x, k.state.y, k.state.theta, k.out.e.norm()});
}

PlotData PlotCollector::data() const {
  PlotData d;
  d.title = title_;
  d.reference = reference_.poses();
  for (std::size_t i = 0; i < agents_.size(); ++i)
    d.agents.push_back({ids_[i].first, ids_[i].second, agents_[i].poses()});
  return d;
}

std::size_t PlotCollector::poses_held() const {
  std::size_t n = reference_.held();
  for (const PlotSeries& s : agents_) n += s.held();
  return n;
}

}  // namespace testbed::sim
