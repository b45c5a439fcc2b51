// A leader chain live (issue 12.4, docs/control.md Finding 5): testbed-server and
// `testbed-robot --fleet` on loopback play a chain of agents on a line reference (a1 follows
// the reference, a(i) follows a(i−1); the scenario of bench/chain.sh and
// tests/robot_client/chain_scenario.h), and its peak |e| stays within the stated
// tolerance of the offline run (testbed-sim) of the same file. And a robot whose |e| passes
// the scenario's divergence_bound ends the experiment with a `diverged` event.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "db/store.h"
#include "tests/integration/harness.h"
#include "tests/robot_client/chain_scenario.h"

namespace testbed::it {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

// The chain of tests/robot_client/chain_scenario.h.
json chain(int n, int control_rate, int log_rate, double duration) {
  return robot::test::chain_scenario_json(n, control_rate, log_rate, duration);
}

// Peak |e| of testbed-sim's samples.csv for the scenario file.
double offline_peak(Testbed& tb, const std::string& file) {
  const fs::path out = tb.dir() / "offline";
  Process sim({bin("testbed-sim"), file, "--out", out.string(), "--quiet"}, tb.dir(), "sim");
  EXPECT_EQ(sim.wait_exit(60s), 0) << sim.err();
  std::ifstream csv(out / "samples.csv");
  std::string line;
  std::getline(csv, line);
  std::vector<std::string> cols;
  for (std::stringstream h(line); std::getline(h, line, ',');) cols.push_back(line);
  const auto col = [&](const std::string& name) {
    return static_cast<std::size_t>(std::find(cols.begin(), cols.end(), name) - cols.begin());
  };
  const std::size_t ex = col("ex"), ey = col("ey");
  double peak = 0;
  while (std::getline(csv, line)) {
    std::vector<double> v;
    for (std::stringstream r(line); std::getline(r, line, ',');) v.push_back(std::atof(line.c_str()));
    if (v.size() > std::max(ex, ey)) peak = std::max(peak, std::hypot(v[ex], v[ey]));
  }
  return peak;
}

// Peak |e| of every sample the store holds of experiment 1.
double live_peak(Testbed& tb) {
  const db::Store store = db::Store::open((tb.dir() / "testbed.db").string(), db::Store::Mode::kReadOnly);
  db::SampleCursor c = store.samples(1, {});
  db::SampleRecord s;
  double peak = 0;
  long n = 0;
  while (c.next(s)) peak = std::max(peak, std::hypot(s.ex, s.ey)), ++n;
  EXPECT_GT(n, 0);
  return peak;
}

void start_fleet(Testbed& tb, int n) {
  tb.daemons().push_back(std::make_unique<Process>(
      std::vector<std::string>{bin("testbed-robot"), "--fleet", std::to_string(n), "--name-prefix",
                               "a", "--server", "127.0.0.1:" + std::to_string(tb.udp_port()),
                               "--quiet"},
      tb.dir(), "fleet"));
}

std::string wait_until_ended(Testbed& tb, std::chrono::seconds guard) {
  std::string status;
  EXPECT_TRUE(eventually([&] {
    status = tb.get("/api/experiments/1").body.value("status", "");
    return status == "finished" || status == "stopped" || status == "aborted";
  }, guard, 50ms)) << tb.server().err();
  return status;
}

// Before the fix, 20 agents at 20 Hz reached |e| of 82.6 m live in 10 s (offline 0.403 m).
TEST(LeaderChainLive, TwentyAgentsAt20HzFollowLikeOffline) {
  Testbed tb("chain20");
  const std::string file = tb.write_scenario("chain.json", chain(20, 20, 10, 6));
  const double offline = offline_peak(tb, file);
  ASSERT_GT(offline, 0.3);
  tb.start_server({"--run", file});
  start_fleet(tb, 20);
  EXPECT_EQ(wait_until_ended(tb, 60s), "finished");
  tb.server().stop();
  const double live = live_peak(tb);
  std::printf("20 agents at 20 Hz: peak |e| offline %.4g m, live %.4g m\n", offline, live);
  EXPECT_LE(live, 1.05 * offline + 0.01);  // the tolerance of docs/control.md, Finding 5
}

TEST(LeaderChainLive, ARobotPastTheDivergenceBoundStopsTheExperimentWithAnEvent) {
  Testbed tb("diverged");
  // a1 cannot keep up (0.05 N m per wheel against a 2 m/s reference): its |e| grows without
  // bound; a2 follows it.
  json j = chain(2, 20, 10, 30);
  j["reference"]["speed"] = 2.0;
  j["robots"] = {{"weak", {{"m", 27}, {"J", 1.42}, {"eta", 18.0}, {"gamma", 9.47}, {"l", 0.23},
                           {"r", 0.101}, {"max_torque", 0.05}}}};
  j["agents"][0]["robot"] = "weak";
  j["divergence_bound"] = 1.0;
  const std::string file = tb.write_scenario("chain.json", j);
  tb.start_server({"--run", file});
  start_fleet(tb, 2);
  EXPECT_EQ(wait_until_ended(tb, 20s), "stopped");
  const json e = tb.get("/api/experiments/1").body;
  EXPECT_EQ(e["stop_reason"], "diverged");
  EXPECT_LT(e["t"].get<double>(), 10.0);
  json events, diverged;  // the store's, written a moment later (docs/api.md)
  eventually([&] {
    events = tb.get("/api/experiments/1/events").body;
    for (const auto& ev : events)
      if (ev["kind"] == "diverged") diverged = ev;
    return !diverged.is_null();
  }, 5s);
  ASSERT_FALSE(diverged.is_null()) << events.dump();
  EXPECT_EQ(diverged["agent"], "a1");
  EXPECT_GT(diverged["detail"]["error"].get<double>(), 1.0);
  EXPECT_EQ(diverged["detail"]["bound"].get<double>(), 1.0);
  EXPECT_GE(diverged["detail"]["t"].get<double>(), 0.0);
  // No robot runs on (stopped; one the STOP reached before its START stays idle).
  EXPECT_TRUE(eventually([&] {
    for (const auto& r : tb.get("/api/robots").body)
      if (r["state"].is_null() || (r["state"]["mode"] != "stopped" && r["state"]["mode"] != "idle"))
        return false;
    return true;
  }, 10s)) << tb.get("/api/robots").body.dump();
}

}  // namespace
}  // namespace testbed::it
