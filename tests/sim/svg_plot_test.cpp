#include "sim/svg_plot.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

namespace testbed::sim {
namespace {

// A leader on a circle of radius 2 m, "f1" following it and "f2" following "f1",
// their errors decaying exponentially from 0.5 m.
PlotData circle_run(double duration = 20, double dt = 0.01) {
  PlotData d;
  d.title = "Circle, two followers";
  d.agents = {{"f1", "reference", {}}, {"f2", "f1", {}}};
  const int n = static_cast<int>(std::lround(duration / dt)) + 1;
  for (int k = 0; k < n; ++k) {
    const double t = k * dt, a = 0.3 * t, th = a + M_PI / 2;
    d.reference.push_back({t, 2 * std::cos(a), 2 * std::sin(a), th, 0});
    for (int i = 0; i < 2; ++i) {
      const double r = 2 - 0.6 * (i + 1), e = 0.5 * (i + 1) * std::exp(-(1.2 - 0.3 * i) * t);
      const double b = a - 0.25 * (i + 1);
      d.agents[i].path.push_back({t, r * std::cos(b) + e, r * std::sin(b), th - 0.25 * (i + 1), e});
    }
  }
  return d;
}

std::string render(const PlotData& d) {
  std::ostringstream os;
  write_svg_plot(os, d);
  return os.str();
}

std::size_t count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (auto p = s.find(what); p != std::string::npos; p = s.find(what, p + what.size())) ++n;
  return n;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// Tags nest and close, nothing follows the root and no raw '&' or '<' in text.
bool well_formed(const std::string& s) {
  std::vector<std::string> open;
  std::size_t i = 0;
  while ((i = s.find('<', i)) != std::string::npos) {
    const std::size_t end = s.find('>', i);
    if (end == std::string::npos) return false;
    const std::string tag = s.substr(i + 1, end - i - 1);
    if (tag.empty()) return false;
    const bool closing = tag[0] == '/', empty = tag.back() == '/';
    const std::string name = tag.substr(closing, tag.find_first_of(" /", closing) - closing);
    if (name.empty() || !std::isalpha(static_cast<unsigned char>(name[0]))) return false;
    if (closing) {
      if (open.empty() || open.back() != name) return false;
      open.pop_back();
      if (open.empty() && end + 2 != s.size()) return false;
    } else if (!empty) {
      open.push_back(name);
    }
    const std::size_t next = s.find('<', end);
    const std::string body = s.substr(end + 1, next == std::string::npos ? 0 : next - end - 1);
    if (body.find('>') != std::string::npos) return false;
    for (std::size_t a = body.find('&'); a != std::string::npos; a = body.find('&', a + 1))
      if (body.find(';', a) == std::string::npos) return false;
    i = end;
  }
  return open.empty();
}

void expect_valid(const std::string& svg) {
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  ASSERT_GE(svg.size(), 7u);
  EXPECT_EQ(svg.substr(svg.size() - 7), "</svg>\n");
  EXPECT_EQ(lower(svg).find("nan"), std::string::npos);
  EXPECT_EQ(lower(svg).find("inf"), std::string::npos);
  EXPECT_TRUE(well_formed(svg));
}

// The number of points in every polyline of the given class.
std::vector<std::size_t> polyline_sizes(const std::string& svg, const std::string& cls) {
  std::vector<std::size_t> sizes;
  const std::string tag = "<polyline class=\"" + cls + "\"";
  for (auto p = svg.find(tag); p != std::string::npos; p = svg.find(tag, p + 1)) {
    const auto a = svg.find("points=\"", p) + 8, b = svg.find('"', a);
    sizes.push_back(count(svg.substr(a, b - a), ","));
  }
  return sizes;
}

TEST(SvgPlot, CircleRunIsACompleteFigure) {
  const PlotData d = circle_run();
  const std::string svg = render(d);
  expect_valid(svg);
  EXPECT_EQ(polyline_sizes(svg, "ref").size(), 1u);
  EXPECT_EQ(polyline_sizes(svg, "path").size(), 2u);
  EXPECT_EQ(polyline_sizes(svg, "err").size(), 2u);
  EXPECT_NE(svg.find(">f1</text>"), std::string::npos);
  EXPECT_NE(svg.find(">f2</text>"), std::string::npos);
  EXPECT_NE(svg.find(">reference</text>"), std::string::npos);
  EXPECT_NE(svg.find("Circle, two followers"), std::string::npos);
  EXPECT_NE(svg.find("x [m]"), std::string::npos);
  EXPECT_NE(svg.find("|e| [m]"), std::string::npos);
  EXPECT_EQ(count(svg, "<polygon"), 2u * 4u);  // two robots at four instants
  EXPECT_EQ(svg.find("<script"), std::string::npos);
  EXPECT_EQ(svg.find("href"), std::string::npos);

  const auto out = std::filesystem::temp_directory_path() / "svg_plot_test.svg";
  std::ofstream(out) << svg;
}

TEST(SvgPlot, LongSeriesAreDownsampledKeepingTheLastPoint) {
  const PlotData d = circle_run(200, 0.01);  // 20001 points
  const std::string svg = render(d);
  expect_valid(svg);
  for (const std::string cls : {"ref", "path", "err"})
    for (std::size_t n : polyline_sizes(svg, cls)) {
      EXPECT_LE(n, 2001u);
      EXPECT_GE(n, 1000u);
    }
  // Short runs are kept whole.
  for (std::size_t n : polyline_sizes(render(circle_run(5, 0.01)), "path")) EXPECT_EQ(n, 501u);
}

TEST(SvgPlot, EscapesTitleAndIds) {
  PlotData d = circle_run(2);
  d.title = "<a&b>";
  d.agents[0].id = "x\"<y>";
  d.agents[1].leader = "x\"<y>";
  const std::string svg = render(d);
  expect_valid(svg);
  EXPECT_NE(svg.find("&lt;a&amp;b&gt;"), std::string::npos);
  EXPECT_EQ(svg.find("<a&b>"), std::string::npos);
  EXPECT_NE(svg.find("x&quot;&lt;y&gt;"), std::string::npos);
}

TEST(SvgPlot, NoAgents) {
  PlotData d = circle_run(2);
  d.agents.clear();
  const std::string svg = render(d);
  expect_valid(svg);
  EXPECT_EQ(polyline_sizes(svg, "ref").size(), 1u);
  expect_valid(render(PlotData{}));
}

TEST(SvgPlot, EmptyPaths) {
  PlotData d;
  d.agents = {{"a", "reference", {}}, {"b", "a", {}}};
  const std::string svg = render(d);
  expect_valid(svg);
  EXPECT_NE(svg.find(">a</text>"), std::string::npos);
  EXPECT_EQ(count(svg, "<polyline"), 0u);
}

TEST(SvgPlot, SinglePointAndZeroExtent) {
  PlotData one;
  one.reference = {{0, 1, 1, 0, 0}};
  one.agents = {{"a", "reference", {{0, 1, 1, 0.5, 0.2}}}};
  expect_valid(render(one));

  PlotData still = circle_run(2);  // every point the same, over time
  for (auto* path : {&still.reference, &still.agents[0].path, &still.agents[1].path})
    for (PlotPose& q : *path) q.x = 3, q.y = -1, q.theta = 0;
  const std::string svg = render(still);
  expect_valid(svg);
  EXPECT_NE(svg.find(">3.0</text>"), std::string::npos);  // a 1 m window around (3, -1)
}

TEST(SvgPlot, ErrorsAtOrBelowZeroAreClampedToTheFloor) {
  PlotData zero = circle_run(2);
  for (PlotAgent& a : zero.agents)
    for (PlotPose& q : a.path) q.error = 0;
  expect_valid(render(zero));

  PlotData tiny = circle_run(2);
  tiny.agents[0].path[3].error = 1e-30;
  tiny.agents[0].path[4].error = -1;
  const std::string svg = render(tiny);
  expect_valid(svg);
  EXPECT_NE(svg.find(">-12</tspan>"), std::string::npos);  // floor at 1e-12
  EXPECT_EQ(svg.find(">-13</tspan>"), std::string::npos);
}

TEST(SvgPlot, NonFiniteValuesAndOddSettingsDoNotLeak) {
  PlotData d = circle_run(2);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  d.agents[0].path[10] = {0.1, nan, inf, nan, nan};
  d.agents[1].path[20].error = inf;
  d.agents[1].leader = "nobody";
  for (int snapshots : {-1, 0, 1, 2, 7}) {
    d.snapshots = snapshots;
    expect_valid(render(d));
  }
}

}  // namespace
}  // namespace testbed::sim
