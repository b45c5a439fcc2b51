#include "sim/plot_series.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "common/check.h"

namespace testbed::sim {

namespace {
constexpr std::size_t kPosesInAll = std::size_t{1} << 20;
constexpr std::size_t kMinPerSeries = 4096;
constexpr double kPinSlack = 1e-9;  // [s], as write_svg_plot looks a snapshot instant up
}  // namespace

PlotSeries::PlotSeries(std::size_t capacity, std::vector<double> pins)
    : capacity_(capacity), pins_(std::move(pins)) {
  TESTBED_CHECK(capacity >= 2, "PlotSeries: capacity must be >= 2");
  TESTBED_CHECK(std::is_sorted(pins_.begin(), pins_.end()), "PlotSeries: pins must be sorted");
}

void PlotSeries::track_extremes(const Indexed& p) {
  const PlotPose& q = p.pose;
  // Replaces slot k when `better` (of the new pose's value against the held one's).
  auto keep = [&](std::size_t k, double v, auto value, auto better) {
    if (!extremes_[k] || better(v, value(extremes_[k]->pose))) extremes_[k] = p;
  };
  const auto less = [](double a, double b) { return a < b; };
  const auto greater = [](double a, double b) { return a > b; };
  if (std::isfinite(q.x) && std::isfinite(q.y)) {
    keep(
        0, q.x, [](const PlotPose& o) { return o.x; }, less);
    keep(
        1, q.x, [](const PlotPose& o) { return o.x; }, greater);
    keep(
        2, q.y, [](const PlotPose& o) { return o.y; }, less);
    keep(
        3, q.y, [](const PlotPose& o) { return o.y; }, greater);
  }
  if (q.error > 0 && std::isfinite(q.error)) {
    keep(
        4, q.error, [](const PlotPose& o) { return o.error; }, less);
    keep(
        5, q.error, [](const PlotPose& o) { return o.error; }, greater);
  }
}

void PlotSeries::add(const PlotPose& pose) {
  const Indexed p{seen_++, pose};
  last_ = p;
  track_extremes(p);
  while (pinned_.size() < pins_.size() && pose.t >= pins_[pinned_.size()] - kPinSlack)
    pinned_.push_back(p);
  if (p.i % stride_ != 0) return;
  if (kept_.size() == capacity_) {
    // Keep index 0, 2s, 4s, …: the series at twice the stride.
    std::size_t n = 0;
    for (std::size_t k = 0; k < kept_.size(); k += 2) kept_[n++] = kept_[k];
    kept_.resize(n);
    stride_ *= 2;
    if (p.i % stride_ != 0) return;
  }
  if (kept_.size() == kept_.capacity())  // grow as push_back would, never past capacity_
    kept_.reserve(std::min(capacity_, std::max<std::size_t>(16, 2 * kept_.capacity())));
  kept_.push_back(pose);
}

std::vector<PlotPose> PlotSeries::poses() const {
  std::vector<Indexed> all;
  all.reserve(kept_.size() + pinned_.size() + extremes_.size() + 1);
  for (std::size_t k = 0; k < kept_.size(); ++k) all.push_back({k * stride_, kept_[k]});
  all.insert(all.end(), pinned_.begin(), pinned_.end());
  for (const auto& e : extremes_)
    if (e) all.push_back(*e);
  if (last_) all.push_back(*last_);
  std::stable_sort(all.begin(), all.end(),
                   [](const Indexed& a, const Indexed& b) { return a.i < b.i; });
  std::vector<PlotPose> out;
  out.reserve(all.size());
  for (std::size_t k = 0; k < all.size(); ++k)
    if (k == 0 || all[k].i != all[k - 1].i) out.push_back(all[k].pose);
  return out;
}

std::size_t PlotSeries::held() const {
  std::size_t n = kept_.size() + pinned_.size() + (last_ ? 1 : 0);
  for (const auto& e : extremes_) n += e ? 1 : 0;
  return n;
}

std::size_t plot_series_capacity(std::size_t agents) {
  return std::max(kMinPerSeries, kPosesInAll / (agents + 1));
}

}  // namespace testbed::sim
