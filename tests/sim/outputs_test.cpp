// Tests of sim/outputs.*: the plot collector's memory is bounded (issue 12.14) and the
// figure it gives is the one drawn from every logged pose.
#include "sim/outputs.h"

#include <gtest/gtest.h>

#include <cmath>
#include <regex>
#include <sstream>
#include <string>

#include "scenario/scenario.h"
#include "sim/simulator.h"

namespace testbed::sim {
namespace {

const std::string kScenarios = std::string(TESTBED_SOURCE_DIR) + "/scenarios/";

std::string render(const PlotData& d) {
  std::ostringstream os;
  write_svg_plot(os, d);
  return os.str();
}

// The figure of a run drawn from every logged pose (what testbed-sim drew before 12.14),
// and the one from a PlotCollector of `capacity` (0: the default).
struct Figures {
  std::string every_pose, collected;
  std::size_t poses_held = 0;  // by the collector, at the end
};

Figures run_and_plot(const scenario::Scenario& sc, std::size_t capacity = 0) {
  Simulator sim(sc);
  const auto ref = scenario::make_trajectory(sc.reference);
  PlotCollector collector(sc, *ref, capacity);
  PlotData all;
  all.title = sc.name;
  for (const scenario::AgentSpec& a : sc.agents) all.agents.push_back({a.id, a.leader, {}});
  double last_t = -1;
  sim.run([&](const AgentTick& k) {
    collector.add(k);
    if (k.t != last_t) {
      const auto r = ref->sample(k.t);
      all.reference.push_back({k.t, r.p.x(), r.p.y(), std::atan2(r.dp.y(), r.dp.x()), 0.0});
      last_t = k.t;
    }
    all.agents[k.agent].path.push_back({k.t, k.state.x, k.state.y, k.state.theta, k.out.e.norm()});
  });
  return {render(all), render(collector.data()), collector.poses_held()};
}

// The SVG with every line's points left out: axes, ticks, labels, legend, robots, links.
std::string frame_of(const std::string& svg) {
  return std::regex_replace(svg, std::regex("(<polyline[^>]*points=\")[^\"]*\""), "$1\"");
}

std::vector<std::size_t> line_sizes(const std::string& svg) {
  std::vector<std::size_t> n;
  const std::regex points("<polyline[^>]*points=\"([^\"]*)\"");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), points); it != std::sregex_iterator();
       ++it) {
    const std::string p = (*it)[1];
    n.push_back(static_cast<std::size_t>(std::count(p.begin(), p.end(), ',')));
  }
  return n;
}

TEST(PlotCollector, ThePapersScenariosFiguresAreUnchanged) {
  for (const char* file :
       {"circle_pentagon.json", "circle_pentagon_odometry.json", "corner_tracking.json",
        "experiment_circle.json", "experiment_lemniscate.json", "lemniscate_wedge.json"}) {
    const Figures f = run_and_plot(scenario::load_scenario_file(kScenarios + file));
    EXPECT_EQ(f.collected, f.every_pose) << file;  // byte for byte
  }
}

TEST(PlotCollector, ALongRunDecimatedDrawsTheSameFrameAndRobots) {
  // 60 s at 100 Hz logged: 6 001 poses a series, decimated to at most 512 (stride 16).
  const scenario::Scenario sc = scenario::load_scenario_file(kScenarios + "circle_pentagon.json");
  const Figures f = run_and_plot(sc, 512);
  EXPECT_NE(f.collected, f.every_pose);  // the lines have fewer points
  EXPECT_EQ(frame_of(f.collected), frame_of(f.every_pose));
  const auto every = line_sizes(f.every_pose), collected = line_sizes(f.collected);
  ASSERT_EQ(collected.size(), every.size());
  for (std::size_t i = 0; i < collected.size(); ++i) {
    EXPECT_GE(collected[i], 256u) << i;  // ≥ capacity / 2 points a line
    EXPECT_LE(collected[i], every[i]) << i;
  }
}

TEST(PlotCollector, MemoryDoesNotGrowWithDuration) {
  // 10^6 log ticks of 2 agents fed without simulating them.
  nlohmann::json j =
      scenario::load_scenario_file(kScenarios + "experiment_circle.json").source_json;
  j["duration"] = 10'000.0;
  j["control_rate"] = 100;
  j["log_rate"] = 100;
  const scenario::Scenario sc = scenario::parse_scenario(j, "long");
  const auto ref = scenario::make_trajectory(sc.reference);
  PlotCollector collector(sc, *ref);
  AgentTick k;
  for (long i = 0; i < log_tick_count(sc); ++i) {
    k.t = tick_time(sc, i);
    k.state.x = std::cos(k.t);
    k.state.y = std::sin(k.t);
    for (std::size_t a = 0; a < sc.agents.size(); ++a) {
      k.agent = a;
      collector.add(k);
    }
  }
  const std::size_t bound =
      plot_series_capacity(sc.agents.size()) + 11;  // + extremes, pins, newest
  const PlotData d = collector.data();
  ASSERT_EQ(d.agents.size(), 2u);
  EXPECT_LE(d.reference.size(), bound);
  for (const PlotAgent& a : d.agents) {
    EXPECT_LE(a.path.size(), bound) << a.id;
    EXPECT_GE(a.path.size(), plot_series_capacity(sc.agents.size()) / 2) << a.id;
    EXPECT_EQ(a.path.back().t, last_log_time(sc)) << a.id;
  }
}

}  // namespace
}  // namespace testbed::sim
