#include "sim/svg_plot.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <iterator>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace testbed::sim {
namespace {

constexpr double kWidth = 1200, kHeight = 560;
constexpr double kTop = 64, kBottom = 480;            // both panels, pixel rows
constexpr double kPlaneLeft = 80, kPlaneRight = 496;  // square: 416 × 416 px
constexpr double kErrLeft = 740, kErrRight = 1170;
constexpr double kLegendLeft = 522;
constexpr std::size_t kMaxPoints = 2000;  // per polyline, before the last point
constexpr int kMaxLegendRows = 15;        // agents, besides reference and link
// Okabe–Ito, black left out (the reference is drawn in black).
constexpr const char* kPalette[] = {"#0072B2", "#D55E00", "#009E73", "#CC79A7",
                                    "#E69F00", "#56B4E9", "#F0E442"};

const char* colour(std::size_t i) { return kPalette[i % std::size(kPalette)]; }

struct Pt {
  double x, y;
};

// Maps data [lo, hi] linearly onto pixels [p0, p1] (p1 < p0 for a y axis).
struct Axis {
  double lo, hi, p0, p1;
  double operator()(double v) const { return p0 + (v - lo) / (hi - lo) * (p1 - p0); }
};

struct Panel {
  Axis x, y;
  Pt operator()(double vx, double vy) const { return {x(vx), y(vy)}; }
};

// Fixed-point, locale-independent, never "nan"/"inf"/"-0.00"; far-off values are clamped.
std::string num(double v, int decimals = 2) {
  v = std::isfinite(v) ? std::clamp(v, -1e12, 1e12) : 0;
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  std::string s(buf, r.ec == std::errc{} ? r.ptr : buf);
  if (s.find_first_not_of("-0.") == std::string::npos) s = s.substr(s[0] == '-');
  return s;
}

std::string stroke(std::string_view colour, double width) {
  return "stroke=\"" + std::string(colour) + "\" stroke-width=\"" + num(width, 1) + "\"";
}

std::string ref_style() { return stroke("#444", 1.5) + " stroke-dasharray=\"7 5\""; }
std::string link_style() {
  return stroke("#777", 1.3) + " stroke-dasharray=\"0.1 3.5\" stroke-linecap=\"round\"";
}
std::string grid_style() { return stroke("#e3e3e3", 1); }
std::string tick_style() { return stroke("#333", 1); }

std::string escape(std::string_view in) {
  constexpr std::string_view kSpecial = "&<>\"'";
  constexpr const char* kEntity[] = {"&amp;", "&lt;", "&gt;", "&quot;", "&apos;"};
  std::string out;
  for (char c : in) {
    if (static_cast<unsigned char>(c) < 0x20 && c != '\t') c = '?';  // not allowed in XML 1.0
    const std::size_t i = kSpecial.find(c);
    out += i == kSpecial.npos ? std::string(1, c) : kEntity[i];
  }
  return out;
}

// At most n UTF-8 code points; long ones keep their head and tail around an ellipsis.
std::string shorten(const std::string& s, std::size_t n) {
  std::vector<std::size_t> starts;  // byte offset of every code point
  for (std::size_t i = 0; i < s.size(); ++i)
    if ((static_cast<unsigned char>(s[i]) & 0xC0) != 0x80) starts.push_back(i);
  if (starts.size() <= n) return s;
  const std::size_t head = n / 2, tail = n - head - 1;
  return s.substr(0, starts[head]) + "\u2026" + s.substr(starts[starts.size() - tail]);
}

// A 1, 2 or 5 × 10^k step giving about `target` intervals over [lo, hi].
double nice_step(double lo, double hi, int target) {
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * mag;
}

std::vector<double> nice_ticks(double lo, double hi, double step) {
  std::vector<double> ticks;
  if (!(hi > lo) || !(step > 0)) return ticks;
  const double first = std::ceil(lo / step - 1e-9);
  for (int i = 0; i <= 50 && (first + i) * step <= hi + 1e-9 * step; ++i)
    ticks.push_back((first + i) * step);
  return ticks;
}

int decimals_for(double step) {
  return std::max(0, -static_cast<int>(std::floor(std::log10(step) + 1e-9)));
}

// Indices 0, s, 2s, … and always the last one, at most kMaxPoints + 1 of them.
std::vector<std::size_t> downsample(std::size_t n) {
  std::vector<std::size_t> idx;
  const std::size_t stride = std::max<std::size_t>(1, (n + kMaxPoints - 1) / kMaxPoints);
  for (std::size_t i = 0; i < n; i += stride) idx.push_back(i);
  if (n > 0 && idx.back() != n - 1) idx.push_back(n - 1);
  return idx;
}

// The first pose at or after t (the last pose when none), nullptr for an empty path.
const PlotPose* at_time(const std::vector<PlotPose>& path, double t) {
  if (path.empty()) return nullptr;
  auto it = std::lower_bound(path.begin(), path.end(), t - 1e-9,
                             [](const PlotPose& p, double v) { return p.t < v; });
  return it == path.end() ? &path.back() : &*it;
}

template <class ToPixel>
void polyline(std::ostream& os, const std::vector<PlotPose>& path, ToPixel to_px,
              std::string_view cls, std::string_view style) {
  std::string pts;
  for (std::size_t i : downsample(path.size())) {
    const Pt p = to_px(path[i]);
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
    pts += num(p.x) + ',' + num(p.y) + ' ';
  }
  if (pts.empty()) return;
  pts.pop_back();
  os << "<polyline class=\"" << cls << "\" fill=\"none\" stroke-linejoin=\"round\" " << style
     << " points=\"" << pts << "\"/>\n";
}

void text(std::ostream& os, Pt p, std::string_view s, std::string_view anchor, int size,
          std::string_view extra = "") {
  os << "<text x=\"" << num(p.x) << "\" y=\"" << num(p.y) << "\" text-anchor=\"" << anchor
     << "\" font-size=\"" << std::to_string(size) << "\"" << extra << ">" << s << "</text>\n";
}

void line(std::ostream& os, Pt a, Pt b, std::string_view style) {
  os << "<line x1=\"" << num(a.x) << "\" y1=\"" << num(a.y) << "\" x2=\"" << num(b.x) << "\" y2=\""
     << num(b.y) << "\" " << style << "/>\n";
}

void frame(std::ostream& os, const Panel& p) {
  os << "<rect x=\"" << num(p.x.p0) << "\" y=\"" << num(p.y.p1) << "\" width=\""
     << num(p.x.p1 - p.x.p0) << "\" height=\"" << num(p.y.p0 - p.y.p1)
     << "\" fill=\"none\" stroke=\"#333\" stroke-width=\"1\"/>\n";
}

void heading(std::ostream& os, const Panel& p, std::string_view s) {
  text(os, {(p.x.p0 + p.x.p1) / 2, kTop - 10}, s, "middle", 14, " font-weight=\"bold\"");
}

void x_grid(std::ostream& os, const Panel& p, double step, std::string_view label) {
  for (double v : nice_ticks(p.x.lo, p.x.hi, step)) {
    const double px = p.x(v);
    line(os, {px, p.y.p0}, {px, p.y.p1}, grid_style());
    line(os, {px, p.y.p0}, {px, p.y.p0 + 5}, tick_style());
    text(os, {px, p.y.p0 + 19}, num(v, decimals_for(step)), "middle", 12);
  }
  text(os, {(p.x.p0 + p.x.p1) / 2, p.y.p0 + 42}, label, "middle", 14);
}

void y_label(std::ostream& os, const Panel& p, double x, std::string_view label) {
  const Pt c{x, (p.y.p0 + p.y.p1) / 2};
  text(os, c, label, "middle", 14, " transform=\"rotate(-90 " + num(c.x) + ' ' + num(c.y) + ")\"");
}

void y_grid(std::ostream& os, const Panel& p, double step, std::string_view label) {
  for (double v : nice_ticks(p.y.lo, p.y.hi, step)) {
    const double py = p.y(v);
    line(os, {p.x.p0, py}, {p.x.p1, py}, grid_style());
    line(os, {p.x.p0 - 5, py}, {p.x.p0, py}, tick_style());
    text(os, {p.x.p0 - 8, py + 4}, num(v, decimals_for(step)), "end", 12);
  }
  y_label(os, p, p.x.p0 - 58, label);
}

template <class F>
void for_each_pose(const PlotData& d, F f) {
  for (const PlotPose& q : d.reference) f(q);
  for (const PlotAgent& a : d.agents)
    for (const PlotPose& q : a.path) f(q);
}

// A square data window (equal scale) around every finite point, padded by 6%.
Panel plane_panel(const PlotData& d) {
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for_each_pose(d, [&](const PlotPose& q) {
    if (!std::isfinite(q.x) || !std::isfinite(q.y)) return;
    x0 = std::min(x0, q.x), x1 = std::max(x1, q.x);
    y0 = std::min(y0, q.y), y1 = std::max(y1, q.y);
  });
  if (x0 > x1) x0 = x1 = y0 = y1 = 0;
  double span = std::max(x1 - x0, y1 - y0) * 1.12;
  if (!(span > 1e-9) || !std::isfinite(span)) span = 1;
  const double cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  return {{cx - span / 2, cx + span / 2, kPlaneLeft, kPlaneRight},
          {cy - span / 2, cy + span / 2, kBottom, kTop}};
}

void robot(std::ostream& os, const Panel& p, const PlotPose& q, double len, const char* fill) {
  const double c = std::cos(q.theta), s = std::sin(q.theta);
  auto at = [&](double fwd, double left) {
    return p(q.x + fwd * c - left * s, q.y + fwd * s + left * c);
  };
  const Pt v[] = {at(len * 2 / 3, 0), at(-len / 3, len * 0.4), at(-len / 3, -len * 0.4)};
  os << "<polygon fill=\"" << fill << "\" stroke=\"#222\" stroke-width=\"0.8\" points=\"";
  for (const Pt& pt : v) os << num(pt.x) << ',' << num(pt.y) << (&pt == &v[2] ? "" : " ");
  os << "\"/>\n";
}

void cross(std::ostream& os, Pt c, double r) {
  const std::string k = stroke("#000", 1.6);
  line(os, {c.x - r, c.y - r}, {c.x + r, c.y + r}, k);
  line(os, {c.x - r, c.y + r}, {c.x + r, c.y - r}, k);
}

bool finite_xy(const PlotPose* q) { return q && std::isfinite(q->x) && std::isfinite(q->y); }

std::pair<double, double> time_span(const PlotData& d) {
  double t0 = INFINITY, t1 = -INFINITY;
  for_each_pose(d, [&](const PlotPose& q) {
    if (std::isfinite(q.t)) t0 = std::min(t0, q.t), t1 = std::max(t1, q.t);
  });
  return t0 > t1 ? std::pair{0.0, 1.0} : std::pair{t0, t1};
}

// Robots as triangles, the reference as a cross and leader links dotted at evenly spread instants.
void snapshots(std::ostream& os, const PlotData& d, const Panel& p) {
  const auto [t0, t1] = time_span(d);
  const double len = 0.03 * (p.x.hi - p.x.lo);
  for (const double t : snapshot_times(t0, t1, d.snapshots)) {
    const PlotPose* ref = at_time(d.reference, t);
    for (const PlotAgent& a : d.agents) {
      const PlotPose* q = at_time(a.path, t);
      const PlotPose* lead = a.leader == "reference" ? ref : nullptr;
      for (const PlotAgent& b : d.agents)
        if (b.id == a.leader && &b != &a) lead = at_time(b.path, t);
      if (finite_xy(q) && finite_xy(lead))
        line(os, p(q->x, q->y), p(lead->x, lead->y), link_style());
    }
    if (finite_xy(ref)) cross(os, p(ref->x, ref->y), 4);
    for (std::size_t i = 0; i < d.agents.size(); ++i) {
      const PlotPose* q = at_time(d.agents[i].path, t);
      if (finite_xy(q) && std::isfinite(q->theta)) robot(os, p, *q, len, colour(i));
    }
  }
}

void plane(std::ostream& os, const PlotData& d) {
  const Panel p = plane_panel(d);
  const double step = nice_step(p.x.lo, p.x.hi, 6);
  auto xy = [&p](const PlotPose& q) { return p(q.x, q.y); };
  heading(os, p, "Paths in the plane");
  x_grid(os, p, step, "x [m]");
  y_grid(os, p, step, "y [m]");
  polyline(os, d.reference, xy, "ref", ref_style());
  for (std::size_t i = 0; i < d.agents.size(); ++i)
    polyline(os, d.agents[i].path, xy, "path", stroke(colour(i), 1.8));
  snapshots(os, d, p);
  frame(os, p);
}

// Decades [lo, hi] (as exponents) holding every positive error, floor ≥ 1e-12.
std::pair<int, int> decades(const PlotData& d) {
  double lo = INFINITY, hi = 0;
  for (const PlotAgent& a : d.agents)
    for (const PlotPose& q : a.path)
      if (q.error > 0 && std::isfinite(q.error))
        lo = std::min(lo, q.error), hi = std::max(hi, q.error);
  if (!(hi > 0)) return {-3, 0};
  const int f = static_cast<int>(std::floor(std::log10(std::max(lo, 1e-12)) + 1e-9));
  const int c = static_cast<int>(std::ceil(std::log10(hi) - 1e-9));
  return {f, std::max(c, f + 1)};
}

void log_grid(std::ostream& os, const Panel& p) {
  const int lo = static_cast<int>(p.y.lo), hi = static_cast<int>(p.y.hi);
  const int every = (hi - lo + 7) / 8;  // at most ~8 labels
  for (int k = lo; k <= hi; ++k) {
    const double py = p.y(k);
    line(os, {p.x.p0, py}, {p.x.p1, py}, grid_style());
    line(os, {p.x.p0 - 5, py}, {p.x.p0, py}, tick_style());
    if ((k % every + every) % every == 0)
      os << "<text x=\"" << num(p.x.p0 - 8) << "\" y=\"" << num(py + 4)
         << "\" text-anchor=\"end\" font-size=\"12\">10<tspan dy=\"-6\" font-size=\"9\">"
         << std::to_string(k) << "</tspan></text>\n";
    for (int m = 2; m <= 9 && k < hi && hi - lo <= 8; ++m)
      line(os, {p.x.p0 - 3, p.y(k + std::log10(m))}, {p.x.p0, p.y(k + std::log10(m))},
           tick_style());
  }
  y_label(os, p, p.x.p0 - 56, "|e| [m]");
}

void errors(std::ostream& os, const PlotData& d) {
  const auto [t0, t1] = time_span(d);
  const auto [lo, hi] = decades(d);
  const double tr = t1 > t0 ? t1 : t0 + 1;
  const Panel p{{t0, tr, kErrLeft, kErrRight}, {double(lo), double(hi), kBottom, kTop}};
  heading(os, p, "Tracking error");
  x_grid(os, p, nice_step(t0, tr, 6), "t [s]");
  log_grid(os, p);
  const double floor = std::pow(10.0, lo);
  auto to_px = [&](const PlotPose& q) {
    const double e = std::isnan(q.error) ? NAN : std::clamp(q.error, floor, std::pow(10.0, hi));
    return p(q.t, std::log10(e));
  };
  for (std::size_t i = 0; i < d.agents.size(); ++i)
    polyline(os, d.agents[i].path, to_px, "err", stroke(colour(i), 1.6));
  frame(os, p);
}

// One legend for both panels, in the gap between them.
void legend(std::ostream& os, const PlotData& d) {
  const std::size_t shown = std::min<std::size_t>(d.agents.size(), kMaxLegendRows);
  const double x = kLegendLeft, row = 22, h = row * (shown + 2 + (shown < d.agents.size())) + 8;
  os << "<rect x=\"" << num(x) << "\" y=\"" << num(kTop) << "\" width=\"140\" height=\"" << num(h)
     << "\" fill=\"#fff\" stroke=\"#bbb\" stroke-width=\"1\" rx=\"3\"/>\n";
  double y = kTop + 8 + row / 2;
  auto entry = [&](std::string_view label) {
    text(os, {x + 40, y + 4.5}, label, "start", 13);
    y += row;
  };
  for (std::size_t i = 0; i < shown; ++i) {
    line(os, {x + 8, y}, {x + 32, y}, stroke(colour(i), 2.5));
    entry(escape(shorten(d.agents[i].id, 12)));
  }
  if (shown < d.agents.size())
    entry(std::string("+").append(std::to_string(d.agents.size() - shown)).append(" more"));
  line(os, {x + 8, y}, {x + 32, y}, ref_style());
  cross(os, {x + 20, y}, 4);
  entry("reference");
  line(os, {x + 8, y}, {x + 32, y}, link_style());
  entry("leader link");
}

}  // namespace

std::vector<double> snapshot_times(double t0, double t1, int snapshots) {
  const int n = t1 > t0 ? snapshots : std::min(snapshots, 1);
  std::vector<double> times;
  for (int k = 0; k < n; ++k) times.push_back(n == 1 ? t1 : t0 + (t1 - t0) * k / (n - 1));
  return times;
}

void write_svg_plot(std::ostream& os, const PlotData& data) {
  const std::string w = num(kWidth, 0), h = num(kHeight, 0);
  os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h
     << "\" viewBox=\"0 0 " << w << ' ' << h << "\" font-family=\"sans-serif\" fill=\"#222\">\n"
     << "<rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>\n";
  text(os, {kWidth / 2, 30}, escape(shorten(data.title, 100)), "middle", 18,
       " font-weight=\"bold\"");
  plane(os, data);
  errors(os, data);
  legend(os, data);
  os << "</svg>\n";
}

}  // namespace testbed::sim
