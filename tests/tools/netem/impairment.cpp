#include "tests/tools/netem/impairment.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace testbed::netem {

namespace {

std::string num(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", x);
  return b;
}

void check_probability(double p, const char* name) {
  if (!(p >= 0 && p <= 1))
    throw std::invalid_argument(std::string(name) + ": expected a percentage in [0, 100] (got " +
                                num(p * 100) + ")");
}
void check_time(double s, const char* name) {
  if (!(s >= 0 && std::isfinite(s)))
    throw std::invalid_argument(std::string(name) + ": expected a time >= 0 (got " + num(s * 1e3) +
                                " ms)");
}

double to_number(const std::string& s, const std::string& what) {
  double v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v))
    throw std::invalid_argument(what + ": expected a number (got '" + s + "')");
  return v;
}

}  // namespace

void Impairment::validate() const {
  check_probability(loss, "loss");
  check_probability(duplicate, "duplicate");
  check_probability(reorder, "reorder");
  check_time(delay, "delay");
  check_time(jitter, "jitter");
  check_time(reorder_gap, "reorder-gap");
  if (jitter > delay)
    throw std::invalid_argument("jitter " + num(jitter * 1e3) + " ms must be <= delay " +
                                num(delay * 1e3) + " ms (a delay is never negative)");
}

ImpairmentModel::ImpairmentModel(Impairment imp, std::uint64_t seed) : imp_(imp), rng_(seed) {
  imp_.validate();
}

bool ImpairmentModel::in_outage(double t) const {
  for (const Outage& o : outages_)
    if (o.covers(t)) return true;
  return false;
}

double ImpairmentModel::draw_delay() {
  if (imp_.jitter == 0) return imp_.delay;
  return imp_.delay + imp_.jitter * (2 * unit_(rng_) - 1);
}

Fate ImpairmentModel::decide(double t) {
  ++stats_.in;
  Fate f;
  if (in_outage(t)) {
    ++stats_.outage;
    return f;
  }
  // Every draw is made whatever the outcome, so that one impairment's setting does not
  // shift the random numbers another one sees.
  const bool lose = unit_(rng_) < imp_.loss;
  const bool dup = unit_(rng_) < imp_.duplicate;
  const bool hold = unit_(rng_) < imp_.reorder;
  const double d0 = draw_delay(), d1 = draw_delay();
  if (lose) {
    ++stats_.lost;
    return f;
  }
  f.copies = dup ? 2 : 1;
  f.delay[0] = d0 + (hold ? imp_.reorder_gap : 0);
  f.delay[1] = d1;
  if (hold) ++stats_.reordered;
  if (dup) ++stats_.duplicated;
  stats_.out += static_cast<std::uint64_t>(f.copies);
  return f;
}

Outage parse_outage(const std::string& text) {
  const auto colon = text.find(':');
  if (colon == std::string::npos)
    throw std::invalid_argument("--outage: expected START_S:DURATION_S (got '" + text + "')");
  Outage o;
  o.start = to_number(text.substr(0, colon), "--outage start");
  o.duration = to_number(text.substr(colon + 1), "--outage duration");
  if (o.start < 0)
    throw std::invalid_argument("--outage: the start must be >= 0 s (got '" + text + "')");
  if (o.duration <= 0)
    throw std::invalid_argument("--outage: the duration must be > 0 s (got '" + text + "')");
  return o;
}

}  // namespace testbed::netem
