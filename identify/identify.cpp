#include "identify/identify.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace testbed::identify {
namespace {

constexpr double kZ95 = 1.959963984540054;  // two-sided 95 % normal quantile
constexpr double kZeroInput = 1e-6;         // rms(u) below this [N, N m]: no input at all
constexpr double kMaxGap = 1.5;             // sample gaps above this many periods split a run
constexpr int kIvIterations = 4;            // refinements of the instrument
constexpr double kResolution = 0.003;       // see resolved()

std::string num(double v, const char* f = "%.3g") {
  char buf[48];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// One equation's signals over the samples kept: speed x (v or ω) and input u (u1 or u2).
struct Series {
  std::vector<double> t, x, u;
};

struct Segment {
  std::size_t begin, end;  // inclusive sample indices of a run without gaps
};

struct Window {
  std::size_t a, b;  // first and last sample
  int segment;
};

// Where the windows are, shared by both equations.
struct Layout {
  std::vector<Segment> segments;  // those with at least one window
  std::vector<Window> windows;
  bool zoh = true;
  double lag = 0;  // interpolated inputs: half a control period [s]
};

enum class Rule { kLeft, kTrapezoid, kSimpson };

// ∫ x dt over samples [a, b] by `rule` (Simpson: the three-point rule for uneven spacing
// on pairs of intervals, the trapezoid on an odd last one).
double integral(const std::vector<double>& t, const std::vector<double>& x, std::size_t a,
                std::size_t b, Rule rule) {
  double sum = 0;
  std::size_t k = a;
  if (rule == Rule::kSimpson)
    for (; k + 2 <= b; k += 2) {
      const double h1 = t[k + 1] - t[k], h2 = t[k + 2] - t[k + 1];
      sum += (h1 + h2) / 6 *
             ((2 - h2 / h1) * x[k] + (h1 + h2) * (h1 + h2) / (h1 * h2) * x[k + 1] +
              (2 - h1 / h2) * x[k + 2]);
    }
  for (; k < b; ++k)
    sum += (rule == Rule::kLeft ? x[k] : 0.5 * (x[k] + x[k + 1])) * (t[k + 1] - t[k]);
  return sum;
}

// Held inputs: ∫u exactly (left rectangle), ∫x by the trapezoid (x is smooth between
// samples, with a kink at each). Otherwise everything is smooth at the sample scale:
// Simpson, and ∫u shifted back by the lag.
double input_integral(const Series& s, const Layout& l, const Window& w) {
  if (l.zoh) return integral(s.t, s.u, w.a, w.b, Rule::kLeft);
  return integral(s.t, s.u, w.a, w.b, Rule::kSimpson) - l.lag * (s.u[w.b] - s.u[w.a]);
}
double speed_integral(const Series& s, const std::vector<double>& x, const Layout& l,
                      const Window& w) {
  return integral(s.t, x, w.a, w.b, l.zoh ? Rule::kTrapezoid : Rule::kSimpson);
}

// Interpolated inputs: the samples resolve the input over a window if Simpson and the
// trapezoid agree on ∫u dt to kResolution of ∫|u| dt. They do not where the controller's
// input moved faster than the log rate shows (a start, a robot leader's jolt): those
// windows would carry an input integral that is wrong, not noisy, so they are left out.
bool resolved(const Series& s, const Layout& l, const Window& w) {
  if (l.zoh) return true;
  const double simpson = integral(s.t, s.u, w.a, w.b, Rule::kSimpson);
  const double trapezoid = integral(s.t, s.u, w.a, w.b, Rule::kTrapezoid);
  double magnitude = 0;
  for (std::size_t k = w.a; k < w.b; ++k)
    magnitude += 0.5 * (std::abs(s.u[k]) + std::abs(s.u[k + 1])) * (s.t[k + 1] - s.t[k]);
  return std::abs(simpson - trapezoid) <= kResolution * magnitude;
}

// The speed the model θ = (1/inertia, friction/inertia) gives under the logged input
// alone, from the logged speed at each run's start: noise-free up to that start value.
std::vector<double> simulate(const Series& s, const Layout& l, double t1, double t2) {
  std::vector<double> x(s.x.size(), 0.0);
  for (const Segment& g : l.segments) {
    x[g.begin] = s.x[g.begin];
    for (std::size_t k = g.begin; k < g.end; ++k) {
      const double dt = s.t[k + 1] - s.t[k];
      const double u =
          l.zoh ? s.u[k] : 0.5 * (s.u[k] + s.u[k + 1]) - l.lag * (s.u[k + 1] - s.u[k]) / dt;
      const double phi = std::exp(-t2 * dt);
      x[k + 1] = phi * x[k] + (1 - phi) * t1 / t2 * u;
    }
  }
  return x;
}

struct Names {
  const char* equation;       // "linear"
  const char* input;          // "u1"
  const char* input_unit;     // "N"
  const char* speed;          // "v"
  const char* inertia;        // "m"
  const char* inertia_unit;   // "kg"
  const char* friction;       // "eta"
  const char* friction_unit;  // "kg/s"
};

constexpr Names kLinear{"linear", "u1", "N", "v", "m", "kg", "eta", "kg/s"};
constexpr Names kAngular{"angular", "u2", "N m", "ω", "J", "kg m²", "gamma", "kg m²/s"};

// Over the samples of the runs that have windows; two passes, so that a nearly constant
// input shows its small std rather than a cancellation's 0.
void input_stats(const Series& s, const Layout& l, EquationFit& f) {
  double n = 0, u = 0, x = 0;
  for (const Segment& g : l.segments)
    for (std::size_t k = g.begin; k <= g.end; ++k) n += 1, u += s.u[k], x += s.x[k];
  if (n == 0) return;
  const double u_mean = u / n, x_mean = x / n;
  double u2 = 0, du2 = 0, dx2 = 0;
  for (const Segment& g : l.segments)
    for (std::size_t k = g.begin; k <= g.end; ++k) {
      u2 += s.u[k] * s.u[k];
      du2 += (s.u[k] - u_mean) * (s.u[k] - u_mean);
      dx2 += (s.x[k] - x_mean) * (s.x[k] - x_mean);
    }
  f.input_rms = std::sqrt(u2 / n);
  f.input_std = std::sqrt(du2 / n);
  f.speed_std = std::sqrt(dx2 / n);
}

// θ (scaled coordinates) and its covariance (physical coordinates) for the rows
// y = A θ. Least squares first; noise on the logged x makes ∫x dt a noisy regressor, and
// where ∫u and ∫x are nearly proportional (u mostly balances friction) even a little of it
// biases 1/inertia badly (errors in variables). So θ is refined by instrumental variables:
// ∫x̂ dt, with x̂ simulated from u by the current θ, stands in for ∫x dt in the normal
// equations (Young's refined IV). Covariance: the IV sandwich (ZᵀA)⁻¹ σ²ZᵀZ (AᵀZ)⁻¹;
// windows share no sample, so white noise leaves the rows independent.
struct Solution {
  Eigen::Vector2d theta;  // (1/inertia, friction/inertia)
  Eigen::Matrix2d cov;
  double ssr = 0, sst = 0;  // residual and total sums of squares of y
};

Solution solve(const Series& s, const Layout& l, const std::vector<const Window*>& used,
               const Eigen::MatrixX2d& a, const Eigen::VectorXd& y, const Eigen::Vector2d& scale,
               const Eigen::JacobiSVD<Eigen::MatrixXd>& svd) {
  const Eigen::Index n = a.rows();
  const Eigen::MatrixX2d as = a * scale.cwiseInverse().asDiagonal();
  Eigen::Vector2d ts = svd.solve(y);  // θ in scaled coordinates
  Eigen::MatrixX2d zs = as;           // the instruments (least squares: the regressors)
  for (int it = 0; it < kIvIterations; ++it) {
    const Eigen::Vector2d th = ts.cwiseQuotient(scale);
    if (!(th(0) > 0 && th(1) > 0)) break;  // no stable model to simulate
    const std::vector<double> xhat = simulate(s, l, th(0), th(1));
    Eigen::MatrixX2d z = a;
    for (Eigen::Index i = 0; i < n; ++i)
      z(i, 1) = -speed_integral(s, xhat, l, *used[static_cast<std::size_t>(i)]);
    const Eigen::MatrixX2d zi = z * scale.cwiseInverse().asDiagonal();
    const Eigen::Vector2d next = (zi.transpose() * as).fullPivLu().solve(zi.transpose() * y);
    if (!next.allFinite()) break;
    ts = next, zs = zi;
  }
  Solution out;
  const Eigen::VectorXd res = y - as * ts;
  out.ssr = res.squaredNorm();
  out.sst = (y.array() - y.mean()).matrix().squaredNorm();
  const Eigen::Matrix2d bread = (zs.transpose() * as).inverse();
  const Eigen::Matrix2d meat = out.ssr / static_cast<double>(n - 2) * zs.transpose() * zs;
  out.cov = scale.cwiseInverse().asDiagonal() * bread * meat * bread.transpose() *
            scale.cwiseInverse().asDiagonal();
  out.theta = ts.cwiseQuotient(scale);
  return out;
}

// inertia = 1/θ1, friction = θ2/θ1 and their 95 % intervals (delta method); the checks
// on the result.
void set_estimates(const Solution& sol, const Names& nm, const IdentifyOptions& o, EquationFit& f) {
  const double t1 = sol.theta(0), t2 = sol.theta(1);
  if (!(t1 > 0)) {
    f.problems.push_back(std::string("the fit gives no positive ") + nm.inertia + " (1/" +
                         nm.inertia + " = " + num(t1) + ")");
    return;
  }
  const double inertia = 1 / t1, friction = t2 / t1;
  const double sd_inertia = std::sqrt(std::max(0.0, sol.cov(0, 0))) / (t1 * t1);
  const Eigen::Vector2d g(-t2 / (t1 * t1), 1 / t1);
  const double sd_friction = std::sqrt(std::max(0.0, g.dot(sol.cov * g)));
  f.inertia.value = inertia;
  f.inertia.ci_low = inertia - kZ95 * sd_inertia;
  f.inertia.ci_high = inertia + kZ95 * sd_inertia;
  f.friction.value = friction;
  f.friction.ci_low = friction - kZ95 * sd_friction;
  f.friction.ci_high = friction + kZ95 * sd_friction;
  if (friction < 0 && f.friction.ci_high < 0)
    f.problems.push_back(std::string("the fitted ") + nm.friction + " is negative (" +
                         num(friction) + ")");
  for (const ParameterEstimate* p : {&f.inertia, &f.friction})
    if (!(p->relative_ci() <= o.max_relative_ci))
      f.problems.push_back("the 95 % CI of " + p->name + " is ±" +
                           num(100 * p->relative_ci(), "%.0f") + " % (limit ±" +
                           num(100 * o.max_relative_ci, "%.0f") + " %)");
}

// One equation: the rows Δx = θ1 ∫u dt − θ2 ∫x dt of the windows the samples resolve, the
// excitation checks, then the estimates.
EquationFit fit(const Series& s, const Layout& l, const Names& nm, const IdentifyOptions& o,
                double window) {
  EquationFit f;
  f.name = nm.equation;
  f.inertia.name = nm.inertia, f.inertia.unit = nm.inertia_unit;
  f.friction.name = nm.friction, f.friction.unit = nm.friction_unit;
  std::vector<const Window*> used;
  for (const Window& w : l.windows)
    if (resolved(s, l, w)) used.push_back(&w);
  f.windows = static_cast<int>(used.size());
  f.unresolved = static_cast<int>(l.windows.size() - used.size());
  input_stats(s, l, f);
  const std::string input = nm.input, unit = nm.input_unit;
  if (f.windows < o.min_windows)
    f.problems.push_back("only " + std::to_string(f.windows) + " windows of " + num(window) +
                         " s (need at least " + std::to_string(o.min_windows) + ")");
  if (f.input_rms <= kZeroInput)
    f.problems.push_back(input + " is zero throughout (rms " + num(f.input_rms) + " " + unit + ")");
  else if (f.input_std < o.min_input_variation * f.input_rms)
    f.problems.push_back(input + " is nearly constant (std " + num(f.input_std) + " " + unit +
                         " around " + num(f.input_rms) + " " + unit + ")");
  const auto n = static_cast<Eigen::Index>(used.size());
  if (n < 3) return f;

  Eigen::MatrixX2d a(n, 2);
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Window& w = *used[static_cast<std::size_t>(i)];
    a(i, 0) = input_integral(s, l, w);
    a(i, 1) = -speed_integral(s, s.x, l, w);
    y(i) = s.x[w.b] - s.x[w.a];
  }
  const Eigen::Vector2d scale = a.colwise().norm().transpose();
  if (!(scale.minCoeff() > 0)) {
    if (f.problems.empty()) f.problems.push_back(std::string(nm.speed) + " is zero throughout");
    f.condition = std::numeric_limits<double>::infinity();
    return f;
  }
  // Thin U needs a dynamic column count (an assertion in Eigen's debug builds).
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a * scale.cwiseInverse().asDiagonal(),
                                              Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::Vector2d sv = svd.singularValues();
  f.condition = sv(1) > 0 ? sv(0) / sv(1) : std::numeric_limits<double>::infinity();
  if (!(f.condition <= o.max_condition))
    f.problems.push_back("∫" + input + " dt and ∫" + nm.speed +
                         " dt are nearly proportional (condition number " + num(f.condition) +
                         "; the input only balances friction)");
  if (!f.problems.empty()) return f;  // the data cannot tell; no estimates

  const Solution sol = solve(s, l, used, a, y, scale, svd);
  f.residual_rms = std::sqrt(sol.ssr / static_cast<double>(n));
  f.r2 = sol.sst > 0 ? 1 - sol.ssr / sol.sst : 0;
  set_estimates(sol, nm, o, f);
  f.identified = f.problems.empty();
  return f;
}

double median_period(const std::vector<IdentSample>& s) {
  std::vector<double> dt;
  for (std::size_t i = 1; i < s.size(); ++i)
    if (s[i].t > s[i - 1].t) dt.push_back(s[i].t - s[i - 1].t);
  if (dt.empty()) return 0;
  std::nth_element(dt.begin(), dt.begin() + static_cast<long>(dt.size() / 2), dt.end());
  return dt[dt.size() / 2];
}

bool usable(const IdentSample& s) {
  return s.valid && std::isfinite(s.t) && std::isfinite(s.v) && std::isfinite(s.omega) &&
         std::isfinite(s.u1) && std::isfinite(s.u2);
}

}  // namespace

void IdentifyOptions::validate() const {
  auto fail = [](const std::string& m) { throw std::invalid_argument(m); };
  if (!(std::isfinite(window) && window > 0)) fail("window: must be > 0 (got " + num(window) + ")");
  if (from && to && *from > *to) fail("from: must not be after to");
  if (!(control_period >= 0)) fail("control_period: must be >= 0");
  if (min_windows < 3) fail("min_windows: must be >= 3");
  if (!(max_relative_ci > 0)) fail("max_relative_ci: must be > 0");
  if (!(max_condition >= 1)) fail("max_condition: must be >= 1");
  if (!(min_input_variation >= 0)) fail("min_input_variation: must be >= 0");
}

double ParameterEstimate::relative_ci() const {
  return value != 0 ? 0.5 * (ci_high - ci_low) / std::abs(value)
                    : std::numeric_limits<double>::infinity();
}

const char* to_string(InputHold h) {
  switch (h) {
    case InputHold::kAuto:
      return "auto";
    case InputHold::kZeroOrderHold:
      return "zoh";
    case InputHold::kInterpolated:
      return "interpolated";
  }
  return "?";
}

Identification identify(const std::vector<IdentSample>& all, const IdentifyOptions& o) {
  o.validate();
  std::vector<IdentSample> s;
  s.reserve(all.size());
  for (const IdentSample& x : all)
    if ((!o.from || x.t >= *o.from) && (!o.to || x.t <= *o.to)) s.push_back(x);
  Identification id;
  id.samples = static_cast<int>(s.size());
  if (!s.empty()) id.t0 = s.front().t, id.t1 = s.back().t;
  id.sample_period = median_period(s);
  const double period = id.sample_period;
  const std::size_t per_window =
      period > 0 ? static_cast<std::size_t>(std::max(1.0, std::round(o.window / period))) : 1;
  id.window = static_cast<double>(per_window) * period;
  const bool at_control_rate =
      o.control_period > 0 && std::abs(period - o.control_period) <= 0.01 * o.control_period;
  id.hold = o.hold != InputHold::kAuto ? o.hold
            : at_control_rate          ? InputHold::kZeroOrderHold
                                       : InputHold::kInterpolated;
  Layout l;
  l.zoh = id.hold == InputHold::kZeroOrderHold;
  l.lag = !l.zoh && o.control_period > 0 && o.control_period < period ? o.control_period / 2 : 0;

  // Runs of usable samples without gaps, cut into windows that share no sample.
  std::size_t i = 0;
  while (i < s.size()) {
    if (!usable(s[i])) {
      ++i;
      continue;
    }
    std::size_t e = i;
    while (e + 1 < s.size() && usable(s[e + 1]) && s[e + 1].t > s[e].t &&
           s[e + 1].t - s[e].t <= kMaxGap * period)
      ++e;
    if (i + per_window <= e) {
      const int segment = static_cast<int>(l.segments.size());
      l.segments.push_back({i, e});
      for (std::size_t a = i; a + per_window <= e; a += per_window + 1)
        l.windows.push_back({a, a + per_window, segment});
    }
    i = e + 1;
  }
  Series lin, ang;
  for (const IdentSample& x : s) {
    lin.t.push_back(x.t), lin.x.push_back(x.v), lin.u.push_back(x.u1);
    ang.t.push_back(x.t), ang.x.push_back(x.omega), ang.u.push_back(x.u2);
  }
  id.linear = fit(lin, l, kLinear, o, id.window);
  id.angular = fit(ang, l, kAngular, o, id.window);
  return id;
}

std::string Identification::message() const {
  std::string out;
  for (const auto* f : {&linear, &angular}) {
    if (f->identified) continue;
    const bool lin = f == &linear;
    out += out.empty() ? "the run has too little excitation to identify " : "; nor to identify ";
    out += lin ? "m and η: " : "J and γ: ";
    for (std::size_t k = 0; k < f->problems.size(); ++k) out += (k ? "; " : "") + f->problems[k];
    const std::string input = lin ? "u1" : "u2";
    const bool said =
        std::any_of(f->problems.begin(), f->problems.end(),
                    [&](const std::string& p) { return p.starts_with(input + " is"); });
    if (!said) out += "; " + input + " std " + num(f->input_std) + (lin ? " N" : " N m");
    out += std::string("; ") + (lin ? "v" : "ω") + " std " + num(f->speed_std) +
           (lin ? " m/s" : " rad/s");
  }
  if (!out.empty())
    out +=
        ". Drive a path whose speed and turn rate keep changing (a slalom of waypoints, a "
        "lemniscate from its start), or widen --from/--to";
  return out;
}

}  // namespace testbed::identify
