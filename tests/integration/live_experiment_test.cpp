// The networked testbed end to end (issue 3): testbed-server and four testbed-robot
// daemons on loopback run the paper's circle pentagon live.
#include <gtest/gtest.h>

#include <cmath>

#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

const std::vector<std::string> kAgents = {"a1", "a2", "a3", "a4"};

// The paper's circle pentagon at a 100 Hz control rate (so that time scale 10 is a
// 1 kHz loop per daemon on a 2-core machine).
json pentagon(double duration) {
  json j = load_json(source("scenarios/circle_pentagon.json"));
  j["control_rate"] = 100;
  j["log_rate"] = 50;
  j["duration"] = duration;
  return j;
}

double norm(const json& v) { return std::hypot(v[0].get<double>(), v[1].get<double>()); }

bool at_rest(const json& robot) {
  const json& s = robot["state"];
  return !s.is_null() && std::abs(s["v"].get<double>()) < 0.01 &&
         std::abs(s["omega"].get<double>()) < 0.01;
}

TEST(LiveExperiment, CirclePentagonAtTimeScale10Converges) {
  Testbed tb("pentagon");
  const std::string file = tb.write_scenario("pentagon.json", pentagon(45));
  tb.start_server({"--time-scale", "10", "--run", file});
  for (const auto& a : kAgents) tb.start_daemon(a);

  // Every agent's |e| < 0.01 m in every look after 30 s of experiment time.
  int looks = 0;
  double worst = 0;
  ASSERT_TRUE(eventually([&] {
    const json e = tb.get("/api/experiments/1").body;
    if (e["status"] == "running" && e["t"].get<double>() >= 31.0) {
      for (const auto& a : e["agents"]) {
        if (a["error"].is_null()) continue;
        worst = std::max(worst, a["error"].get<double>());
      }
      ++looks;
    }
    return e["status"] == "finished";
  }, 60s, 20ms)) << tb.server().err();
  EXPECT_GT(looks, 3);
  EXPECT_LT(worst, 0.01);
  std::printf("max |e| after 30 s over %d looks: %.3g m\n", looks, worst);

  const json robots = tb.get("/api/robots").body;
  ASSERT_EQ(robots.size(), 4u);
  for (const auto& r : robots) {
    EXPECT_EQ(r["link"], "connected") << r["name"];
    EXPECT_EQ(r["sequence_gaps"], 0) << r["name"] << ": the server missed datagrams";
    EXPECT_LT(norm(r["state"]["e"]), 0.01) << r["name"];
  }
  // After the stop every robot comes to rest.
  EXPECT_TRUE(eventually([&] {
    const json rs = tb.get("/api/robots").body;
    for (const auto& r : rs)
      if (!at_rest(r) || r["state"]["mode"] != "stopped") return false;
    return true;
  }, 10s));

  // SIGTERM leaves no process behind, and they all exit 0.
  tb.server().signal(SIGTERM);
  EXPECT_EQ(tb.server().wait_exit(), 0) << tb.server().err();
  for (auto& d : tb.daemons()) {
    d->signal(SIGTERM);
    EXPECT_EQ(d->wait_exit(), 0) << d->err();
  }
}

TEST(LiveExperiment, FollowerStopsWhenItsLeaderDaemonIsKilled) {
  Testbed tb("leader_killed");
  const std::string file = tb.write_scenario("pentagon.json", pentagon(120));
  tb.start_server({"--time-scale", "2", "--run", file});
  std::vector<Process*> d;
  for (const auto& a : kAgents) d.push_back(&tb.start_daemon(a));

  ASSERT_TRUE(eventually([&] {
    const json e = tb.get("/api/experiments/1").body;
    return e["status"] == "running" && e["t"].get<double>() >= 12.0;
  }, 60s)) << tb.server().err();

  // Kill a1 (the leader of a3); a3 must come to a controlled stop within
  // stop_timeout + 0.5 s of experiment time, and the server must mark a1 lost.
  const double stop_timeout = 1.0;
  const double t_kill = tb.get("/api/experiments/1").body["t"].get<double>();
  d[0]->kill_now();
  double t_rest = -1;
  ASSERT_TRUE(eventually([&] {
    const json rs = tb.get("/api/robots").body;
    const json a3 = robot(rs, "a3");
    if (a3["state"]["mode"] == "stopped" && at_rest(a3)) {
      t_rest = a3["state"]["t"].get<double>();
      return true;
    }
    return false;
  }, 20s, 5ms));
  EXPECT_LE(t_rest - t_kill, stop_timeout + 0.5);
  std::printf("follower at rest %.3f s (experiment time) after its leader was killed\n", t_rest - t_kill);
  const json a3 = robot(tb.get("/api/robots").body, "a3");
  EXPECT_EQ(a3["state"]["stop_reason"], "timeout");
  EXPECT_TRUE(eventually([&] { return robot(tb.get("/api/robots").body, "a1")["link"] == "lost"; }, 5s));
  // The other branch of the formation is unaffected.
  const json rs = tb.get("/api/robots").body;
  for (const char* name : {"a2", "a4"}) {
    EXPECT_EQ(robot(rs, name)["state"]["mode"], "running") << name;
    EXPECT_LT(robot(rs, name)["state"]["error"].get<double>(), 0.01) << name;
  }
  tb.server().signal(SIGTERM);
  EXPECT_EQ(tb.server().wait_exit(), 0);
}

TEST(LiveExperiment, ApiLifecycleStartStopAndErrors) {
  Testbed tb("api");
  tb.start_server({"--time-scale", "10"});
  for (const auto& a : kAgents) tb.start_daemon(a);
  ASSERT_TRUE(eventually([&] { return tb.get("/api/robots").body.size() == 4; }, 10s));

  // A bad scenario gets 400 with the message testbed-sim would print.
  json bad = pentagon(20);
  bad["agents"][2]["offset"] = "wide";
  const HttpResult r400 = tb.post("/api/experiments", bad.dump());
  EXPECT_EQ(r400.status, 400);
  EXPECT_EQ(r400.body["error"], "scenario: agents[2].offset: expected [Lxoff, Lyoff]");
  EXPECT_EQ(tb.post("/api/experiments", "{not json").status, 400);
  EXPECT_EQ(tb.get("/api/experiments/7").status, 404);
  EXPECT_EQ(tb.post("/api/experiments/7/start").status, 404);

  const HttpResult created = tb.post("/api/experiments", pentagon(600).dump());
  ASSERT_EQ(created.status, 201);
  const int id = created.body["id"];
  const std::string base = "/api/experiments/" + std::to_string(id);
  EXPECT_EQ(tb.get(base).body["status"], "created");
  ASSERT_TRUE(eventually([&] { return tb.post(base + "/start").status == 200; }, 10s));
  EXPECT_EQ(tb.get(base).body["status"], "running");
  EXPECT_EQ(tb.post("/api/experiments", pentagon(10).dump()).status, 409);  // one at a time
  ASSERT_TRUE(eventually([&] { return tb.get(base).body["t"].get<double>() > 5; }, 20s));
  const HttpResult stopped = tb.post(base + "/stop");
  EXPECT_EQ(stopped.status, 200);
  EXPECT_EQ(stopped.body["status"], "stopped");
  EXPECT_EQ(tb.post(base + "/stop").status, 409);
  EXPECT_EQ(tb.post(base + "/start").status, 409);  // finished experiments do not restart
  EXPECT_TRUE(eventually([&] {
    for (const auto& r : tb.get("/api/robots").body)
      if (!at_rest(r)) return false;
    return true;
  }, 10s));

  // E-STOP: every robot to zero torque, held.
  const HttpResult second = tb.post("/api/experiments", pentagon(600).dump());
  ASSERT_EQ(second.status, 201);
  const std::string b2 = "/api/experiments/" + std::to_string(second.body["id"].get<int>());
  ASSERT_TRUE(eventually([&] { return tb.post(b2 + "/start").status == 200; }, 10s));
  ASSERT_TRUE(eventually([&] { return tb.get(b2).body["t"].get<double>() > 3; }, 20s));
  EXPECT_EQ(tb.post("/api/estop").status, 200);
  EXPECT_EQ(tb.get(b2).body["status"], "stopped");
  EXPECT_EQ(tb.get(b2).body["stop_reason"], "estop");
  EXPECT_TRUE(eventually([&] {
    for (const auto& r : tb.get("/api/robots").body)
      if (r["state"]["mode"] != "estopped" || r["state"]["tau_r"] != 0.0 || r["state"]["tau_l"] != 0.0)
        return false;
    return true;
  }, 10s));
  EXPECT_EQ(tb.get("/api/experiments").body["experiments"].size(), 2u);
}

TEST(LiveExperiment, SigtermStopsTheRunningExperimentAndItsRobots) {
  Testbed tb("sigterm");
  const std::string file = tb.write_scenario("pentagon.json", pentagon(600));
  tb.start_server({"--time-scale", "5", "--run", file});
  for (const auto& a : kAgents) tb.start_daemon(a);
  ASSERT_TRUE(eventually([&] {
    const json e = tb.get("/api/experiments/1").body;
    return e["status"] == "running" && e["t"].get<double>() > 3;
  }, 30s));
  tb.server().signal(SIGTERM);
  EXPECT_EQ(tb.server().wait_exit(), 0) << tb.server().err();
  EXPECT_NE(tb.server().err().find("stopped {\"reason\":\"server shutdown\""), std::string::npos)
      << tb.server().err();
  // Every robot was commanded to stop (not merely timed out).
  for (auto& d : tb.daemons()) {
    EXPECT_TRUE(eventually([&] { return d->err().find("mode stopped (command)") != std::string::npos; }, 5s))
        << d->err();
    d->signal(SIGTERM);
    EXPECT_EQ(d->wait_exit(), 0);
  }
}

}  // namespace
}  // namespace testbed::it
