// The store through HTTP (issue 4): history, samples (streamed), events, stats, notes
// and tags, with missing ids and bad parameters; and the record after a restart.
#include <gtest/gtest.h>

#include <set>
#include <sstream>

#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

class StoreApiTest : public ::testing::Test {
 protected:
  void SetUp() override {
    json sc = load_json(source("scenarios/circle_pentagon.json"));
    sc["control_rate"] = 100;
    sc["duration"] = 12;
    tb_.start_server({"--time-scale", "10", "--run", tb_.write_scenario("p.json", sc)});
    for (const char* a : {"a1", "a2", "a3", "a4"}) tb_.start_daemon(a);
    ASSERT_TRUE(eventually([&] { return tb_.get("/api/experiments/1").body["status"] == "finished"; }, 60s))
        << tb_.server().err();
    // The store trails the live state by at most a writer flush (50 ms).
    ASSERT_TRUE(eventually([&] {
      for (const auto& e : tb_.get("/api/experiments/1/events").body)
        if (e["kind"] == "finished") return true;
      return false;
    }, 10s));
  }
  Testbed tb_{"store_api"};
};

TEST_F(StoreApiTest, HistoryListsNewestFirstAndPages) {
  const HttpResult r = tb_.get("/api/experiments");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.body["total"], 1);
  ASSERT_EQ(r.body["experiments"].size(), 1u);
  EXPECT_EQ(r.body["experiments"][0]["status"], "finished");
  EXPECT_EQ(r.body["experiments"][0]["kind"], "live");
  EXPECT_EQ(r.body["experiments"][0]["agents"], 4);
  EXPECT_EQ(tb_.get("/api/experiments?limit=1&offset=1").body["experiments"].size(), 0u);
  EXPECT_EQ(tb_.get("/api/experiments?limit=0").status, 400);
  EXPECT_EQ(tb_.get("/api/experiments?offset=-1").status, 400);
  EXPECT_EQ(tb_.get("/api/experiments?limit=abc").status, 400);
}

TEST_F(StoreApiTest, ExperimentCarriesItsRecord) {
  const json e = tb_.get("/api/experiments/1").body;
  EXPECT_EQ(e["live"], true);
  EXPECT_EQ(e["kind"], "live");
  EXPECT_FALSE(e["git_commit"].get<std::string>().empty());
  EXPECT_EQ(tb_.get("/api/experiments/2").status, 404);
  EXPECT_EQ(tb_.get("/api/experiments/x").status, 404);
}

TEST_F(StoreApiTest, SamplesStreamAsCsvAndJsonWithFilters) {
  const HttpResult csv = tb_.get("/api/experiments/1/samples?agent=a2&format=csv");
  ASSERT_EQ(csv.status, 200) << csv.text;
  EXPECT_NE(csv.content_type.find("text/csv"), std::string::npos);
  std::istringstream lines(csv.text);
  std::string header, line;
  std::getline(lines, header);
  EXPECT_EQ(header, "t,agent,x,y,theta,v,omega,ex,ey,u1,u2,tau_r,tau_l");
  int rows = 0;
  while (std::getline(lines, line)) {
    ++rows;
    EXPECT_NE(line.find(",a2,"), std::string::npos);
  }
  EXPECT_GT(rows, 400);  // 12 s at the 50 Hz report rate, about 600
  const HttpResult js = tb_.get("/api/experiments/1/samples?agent=a1&from=2&to=3");
  ASSERT_EQ(js.status, 200);
  ASSERT_TRUE(js.body.is_array());
  EXPECT_GT(js.body.size(), 10u);
  for (const auto& s : js.body) {
    EXPECT_GE(s["t"].get<double>(), 2.0);
    EXPECT_LE(s["t"].get<double>(), 3.0);
    EXPECT_EQ(s["agent"], "a1");
  }
  const HttpResult all = tb_.get("/api/experiments/1/samples");
  EXPECT_EQ(all.status, 200);
  EXPECT_GT(all.body.size(), 4 * 400u);

  EXPECT_EQ(tb_.get("/api/experiments/9/samples").status, 404);
  EXPECT_EQ(tb_.get("/api/experiments/1/samples?agent=zz").status, 404);
  EXPECT_EQ(tb_.get("/api/experiments/1/samples?from=soon").status, 400);
  EXPECT_EQ(tb_.get("/api/experiments/1/samples?from=5&to=1").status, 400);
  EXPECT_EQ(tb_.get("/api/experiments/1/samples?format=xml").status, 400);
  EXPECT_EQ(tb_.get("/api/experiments/1/samples?colour=red").status, 400);
}

TEST_F(StoreApiTest, EventsAndStats) {
  const HttpResult ev = tb_.get("/api/experiments/1/events");
  ASSERT_EQ(ev.status, 200);
  std::set<std::string> kinds;
  for (const auto& e : ev.body) kinds.insert(e["kind"]);
  for (const char* k : {"started", "mode", "link", "finished"}) EXPECT_TRUE(kinds.count(k)) << k;
  const HttpResult st = tb_.get("/api/experiments/1/stats");
  ASSERT_EQ(st.status, 200);
  for (const char* a : {"a1", "a2", "a3", "a4"}) {
    ASSERT_TRUE(st.body["agents"].contains(a)) << a;
    EXPECT_EQ(st.body["agents"][a]["packet_loss_percent"], 0.0) << a;
    EXPECT_TRUE(st.body["agents"][a]["settled"].get<bool>()) << a;
  }
  EXPECT_GT(st.body["min_distance"].get<double>(), 0.1);
  EXPECT_EQ(tb_.get("/api/experiments/5/events").status, 404);
  EXPECT_EQ(tb_.get("/api/experiments/5/stats").status, 404);
}

TEST_F(StoreApiTest, NotesAndTagsAndTheRecordAfterARestart) {
  const HttpResult ok = tb_.patch("/api/experiments/1", R"({"notes": "dusty floor", "tags": ["baseline", "lab-2"]})");
  ASSERT_EQ(ok.status, 200) << ok.text;
  EXPECT_EQ(ok.body["notes"], "dusty floor");
  EXPECT_EQ(tb_.patch("/api/experiments/1", R"({"status": "running"})").status, 400);  // only notes and tags
  EXPECT_EQ(tb_.patch("/api/experiments/1", R"({"tags": "baseline"})").status, 400);
  EXPECT_EQ(tb_.patch("/api/experiments/1", "not json").status, 400);
  EXPECT_EQ(tb_.patch("/api/experiments/1", "{}").status, 400);
  EXPECT_EQ(tb_.patch("/api/experiments/7", R"({"notes": "x"})").status, 404);

  // The record outlives the server.
  tb_.server().signal(SIGTERM);
  ASSERT_EQ(tb_.server().wait_exit(), 0);
  tb_.start_server({}, tb_.udp_port());
  const json e = tb_.get("/api/experiments/1").body;
  EXPECT_EQ(e["live"], false);
  EXPECT_EQ(e["status"], "finished");
  EXPECT_EQ(e["notes"], "dusty floor");
  EXPECT_EQ(e["tags"], json::array({"baseline", "lab-2"}));
  EXPECT_EQ(e["agents"].size(), 4u);
  EXPECT_EQ(tb_.get("/api/experiments/1/stats").status, 200);
}

}  // namespace
}  // namespace testbed::it

namespace testbed::it {
namespace {

// The dashboard's routes for a past experiment: the scenario it ran and its reference path.
TEST_F(StoreApiTest, ScenarioAndReferencePathOfAPastExperiment) {
  const HttpResult sc = tb_.get("/api/experiments/1/scenario");
  ASSERT_EQ(sc.status, 200);
  EXPECT_EQ(sc.body["name"], "circle-pentagon");
  EXPECT_EQ(sc.body["duration"], 12);
  EXPECT_EQ(sc.body["agents"].size(), 4u);
  const HttpResult ref = tb_.get("/api/experiments/1/reference?points=5");
  ASSERT_EQ(ref.status, 200);
  ASSERT_EQ(ref.body["x"].size(), 5u);
  EXPECT_DOUBLE_EQ(ref.body["t"][4].get<double>(), 12.0);
  // circle_pentagon.json: V = 0.5 m/s, ω = 0.1 rad/s from the origin: radius 5 m about (0, 5).
  for (std::size_t k = 0; k < 5; ++k)
    EXPECT_NEAR(std::hypot(ref.body["x"][k].get<double>(), ref.body["y"][k].get<double>() - 5), 5, 1e-9);
  EXPECT_EQ(tb_.get("/api/experiments/9/scenario").status, 404);
  EXPECT_EQ(tb_.get("/api/experiments/9/reference").status, 404);
  EXPECT_EQ(tb_.get("/api/experiments/1/reference?points=0").status, 400);
}

}  // namespace
}  // namespace testbed::it
