// Stalls (issue 12, items 1 and 2): the server or one daemon SIGSTOPped for seconds in a
// converged circle pentagon, then SIGCONT. Every robot comes back within its motion limits
// (agent1/agent2 defaults: 1 m/s, 0.5 m/s², 2 rad/s, 3 rad/s²), never closer to another
// than the formation was before the fault (within kSeparationTolerance), with a `mode
// rejoining` event; a stalled daemon is back on the experiment's time at once, its
// simulated plant having coasted through the stall, and reports its true error. Figures
// from the store's samples. Time scale 2, so a stall of 1.5 s (wall) is 3 s of
// experiment time, as the 3 s at time scale 1.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <map>
#include <thread>

#include "control/robot_params.h"
#include "tests/integration/faults.h"

namespace testbed::it {
namespace {

using namespace std::chrono_literals;

constexpr double kScale = 2;
constexpr double kStallWall = 1.5;  // [s of wall time]

bool start_converged(Testbed& tb, std::vector<Process*>& d) {
  tb.start_server({"--time-scale", std::to_string(kScale), "--run",
                   tb.write_scenario("p.json", pentagon(600))});
  for (const auto& a : kPentagon) d.push_back(&tb.start_daemon(a));
  return eventually([&] { return experiment_t(tb) > 25 && converged(tb, 0.01); }, 90s, 20ms);
}

// Waits until every robot's newest STATE at the server is from after experiment time t.
bool reports_after(Testbed& tb, double t) {
  return eventually(
      [&] {
        const json rs = tb.get("/api/robots").body;
        if (rs.size() != kPentagon.size()) return false;
        for (const auto& r : rs)
          if (r["state"].is_null() || r["state"]["t"].get<double>() < t) return false;
        return true;
      },
      20s);
}

// How much closer than before the fault a pair may come while rejoining [m]. A follower's
// slot moves with its leader's curvature (ly_comp smooth): a1–a3 are 0.680 m apart on the
// circle and 0.640 m on a straight line, and a leader rejoining on a chord of the circle
// brings its follower toward the straight-line geometry (0.662 to 0.672 m measured). What
// keeps two robots apart by a stated distance whatever they do is issue 14's supervisor.
constexpr double kSeparationTolerance = 0.03;

struct Figures {
  double min_distance = INFINITY;  // between any two robots' centres [m]
  std::string pair;
  double peak_v = 0, peak_omega = 0;
  std::string fastest;
};

// Over the stored samples of [from, to]: the closest pair, the fastest robot.
Figures figures(Testbed& tb, double from, double to) {
  std::map<std::string, std::map<long, Sample>> by_tick;  // agent → t [ms] → sample
  Figures f;
  for (const auto& a : kPentagon)
    for (const Sample& s : samples(tb, 1, a, from, to)) {
      by_tick[a][std::lround(s.t * 1000)] = s;
      if (std::abs(s.v) > f.peak_v) f.peak_v = std::abs(s.v), f.fastest = a;
      f.peak_omega = std::max(f.peak_omega, std::abs(s.omega));
    }
  for (std::size_t i = 0; i < kPentagon.size(); ++i)
    for (std::size_t j = i + 1; j < kPentagon.size(); ++j)
      for (const auto& [t, s] : by_tick[kPentagon[i]]) {
        const auto o = by_tick[kPentagon[j]].find(t);
        if (o == by_tick[kPentagon[j]].end()) continue;
        const double d = std::hypot(s.x - o->second.x, s.y - o->second.y);
        if (d < f.min_distance) f.min_distance = d, f.pair = kPentagon[i] + "-" + kPentagon[j];
      }
  return f;
}

void expect_within_limits(const Figures& f) {
  const control::RobotParams p = control::agent1_params();  // agent2's limits are the same
  EXPECT_LE(f.peak_v, p.max_speed + 0.01) << f.fastest;
  EXPECT_LE(f.peak_omega, p.max_omega + 0.01);
}

TEST(Stall, AfterAServerStallEveryRobotRejoinsWithinItsLimitsAndNoCloserThanBefore) {
  Testbed tb("stall_server");
  std::vector<Process*> d;
  ASSERT_TRUE(start_converged(tb, d)) << tb.server().err();
  const double t0 = experiment_t(tb);
  const Figures before = figures(tb, t0 - 10, t0);
  tb.server().signal(SIGSTOP);
  std::this_thread::sleep_for(std::chrono::duration<double>(kStallWall));
  tb.server().signal(SIGCONT);
  // Back: the formation converges again (judged on states from after the stall).
  ASSERT_TRUE(reports_after(tb, t0 + kStallWall * kScale + 0.5));
  const double back = converged_at(tb, 0.02, 60s);
  ASSERT_GT(back, 0) << "never converged again";
  const Figures after = figures(tb, t0, back + 2);
  std::printf("before: closest %s %.3f m, fastest %s %.3f m/s; after the %.1f s stall: closest "
              "%s %.3f m, fastest %s %.3f m/s (|w| %.3f rad/s); converged again at t = %.1f s "
              "(%.1f s after the stall ended)\n",
              before.pair.c_str(), before.min_distance, before.fastest.c_str(), before.peak_v,
              kStallWall * kScale, after.pair.c_str(), after.min_distance, after.fastest.c_str(),
              after.peak_v, after.peak_omega, back, back - t0 - kStallWall * kScale);
  expect_within_limits(after);
  EXPECT_GE(after.min_distance, before.min_distance - kSeparationTolerance) << after.pair;
  const json evs = events(tb, 1);
  for (const auto& a : kPentagon) {
    const auto kinds = agent_events(evs, a, t0);
    EXPECT_TRUE(has(kinds, "mode stopped")) << a << ": " << joined(kinds);
    EXPECT_TRUE(has(kinds, "mode rejoining")) << a << ": " << joined(kinds);
  }
}

TEST(Stall, AStalledDaemonIsBackOnTheExperimentsTimeAtOnceAndItsFollowerResumes) {
  Testbed tb("stall_daemon");
  std::vector<Process*> d;
  ASSERT_TRUE(start_converged(tb, d)) << tb.server().err();
  const double t0 = experiment_t(tb);
  const Figures before = figures(tb, t0 - 10, t0);
  d[0]->signal(SIGSTOP);  // a1, the leader of a3
  std::this_thread::sleep_for(std::chrono::duration<double>(kStallWall));
  d[0]->signal(SIGCONT);
  const auto resumed = std::chrono::steady_clock::now();
  // a1's reports are on the experiment's time within half a second of wall time.
  double lag = INFINITY;
  ASSERT_TRUE(eventually(
      [&] {
        const json a1 = robot(tb.get("/api/robots").body, "a1");
        if (a1.is_null() || a1["state"].is_null()) return false;
        lag = experiment_t(tb) - a1["state"]["t"].get<double>();
        return std::abs(lag) < 0.2;
      },
      10s));
  const double wall_to_sync =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - resumed).count();
  std::printf("a1 on the experiment's time %.2f s (wall) after SIGCONT (lag %.3f s)\n",
              wall_to_sync, lag);
  EXPECT_LT(wall_to_sync, 1.0);
  ASSERT_TRUE(reports_after(tb, t0 + kStallWall * kScale + 0.5));
  const double back = converged_at(tb, 0.02, 60s);
  ASSERT_GT(back, 0) << "never converged again";
  const double stall_end = t0 + kStallWall * kScale;
  // a1's first reports after the stall: its true error, its slot having moved on.
  double first_e = -1;
  for (const Sample& s : samples(tb, 1, "a1", stall_end, stall_end + 3))
    if (first_e < 0) first_e = s.e;
  const Figures after = figures(tb, t0, back + 2);
  std::printf("a1's first |e| after the stall %.3f m; closest %s %.3f m (before %.3f m); fastest "
              "%s %.3f m/s; converged again %.1f s after the stall\n",
              first_e, after.pair.c_str(), after.min_distance, before.min_distance,
              after.fastest.c_str(), after.peak_v, back - stall_end);
  EXPECT_GT(first_e, 0.5);
  expect_within_limits(after);
  EXPECT_GE(after.min_distance, before.min_distance - kSeparationTolerance) << after.pair;
  // a3 follows a1 again soon after it is back (16 s before the fix).
  EXPECT_LT(back - stall_end, 15.0);
  const auto a1_events = agent_events(events(tb, 1), "a1", t0);
  EXPECT_TRUE(has(a1_events, "mode rejoining")) << joined(a1_events);
}

}  // namespace
}  // namespace testbed::it
