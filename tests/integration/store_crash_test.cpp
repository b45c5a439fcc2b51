// The store survives a killed server (issue 4): kill -9 mid-experiment, restart, and
// the record is intact up to about the last 100 ms, with the experiment aborted.
#include <gtest/gtest.h>
#include "db/store.h"
#include "tests/integration/harness.h"
#include "tests/integration/store_checks.h"

namespace testbed::it {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

TEST(StoreCrash, KilledServerLeavesAnIntactAbortedRecord) {
  Testbed tb("store_crash");
  json sc = load_json(source("scenarios/circle_pentagon.json"));
  sc["control_rate"] = 100;
  sc["duration"] = 600;
  const double scale = 2;
  tb.start_server({"--time-scale", "2", "--run", tb.write_scenario("p.json", sc)});
  for (const char* a : {"a1", "a2", "a3", "a4"}) tb.start_daemon(a);
  ASSERT_TRUE(eventually([&] {
    const json e = tb.get("/api/experiments/1").body;
    return e["status"] == "running" && e["t"].get<double>() > 4;
  }, 30s));
  // The newest STATE the server had of each robot just before it dies.
  const json robots = tb.get("/api/robots").body;
  tb.server().kill_now();  // SIGKILL

  const std::string path = (tb.dir() / "testbed.db").string();
  tb.start_server({"--time-scale", "2"}, tb.udp_port());  // the same store and port
  expect_aborted_record(tb, path);
  db::Store store = db::Store::open(path, db::Store::Mode::kReadOnly);
  for (const auto& r : robots) {
    const std::string name = r["name"];
    const double t_seen = r["state"]["t"];
    const double t_last = newest_sample_t(store, name);
    // Written: everything but what arrived in about the last 100 ms of wall time
    // (two flush intervals of 50 ms), i.e. 0.2 s of experiment time at scale 2.
    EXPECT_GE(t_last, t_seen - 0.1 * scale - 0.02) << name;
    std::printf("%s: newest sample stored t = %.3f s, newest seen by the API t = %.3f s\n", name.c_str(),
                t_last, t_seen);
  }
  // The new server numbers on from the store and serves the old record's robots again.
  EXPECT_TRUE(eventually([&] { return tb.get("/api/robots").body.size() == 4; }, 10s));
  tb.server().signal(SIGTERM);
  EXPECT_EQ(tb.server().wait_exit(), 0);
}

}  // namespace
}  // namespace testbed::it
