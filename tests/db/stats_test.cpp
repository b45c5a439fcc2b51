// db/stats.*: no statistic claims settled on no data (issue 12, item 8). The error
// statistics count only the samples that carry a tracking error (the law ran on data);
// an agent without one has settled, settling_time and final_error null, and no_data says why.
#include "db/stats.h"

#include <gtest/gtest.h>

#include <string>

#include "tests/db/store_test_util.h"

namespace testbed::db {
namespace {

using nlohmann::json;

class Stats : public ::testing::Test {
 protected:
  Store store = Store::open(":memory:");

  std::int64_t experiment(const std::string& kind) {
    ExperimentRecord e = test::experiment_record(1, "running");
    e.kind = kind;
    const std::int64_t id = store.create_experiment(e);
    for (const char* a : {"a1", "a2"}) store.insert_agent(test::agent_record(id, a));
    return id;
  }
  // A sample of `agent` at t with |e| = err in `mode`; live ones with an input carry a latency.
  void sample(std::int64_t id, const std::string& agent, double t, double err,
              const std::string& mode, bool input) {
    SampleRecord s = test::sample_record(id, agent, t, ++seq_);
    s.ex = err, s.ey = 0;
    s.mode = mode;
    if (input) {
      s.latency = 0.004;
    } else {
      s.latency.reset();
    }
    store.insert_sample(s);
  }
  std::int64_t seq_ = 0;
};

// The case: a robot whose law never ran on data (assigned, then waiting, its
// STATEs reporting e = 0) was said `settled: true, final_error 0`.
TEST_F(Stats, AgentWhoseLawNeverRanHasNoErrorStatistics) {
  const std::int64_t id = experiment("live");
  for (int k = 0; k < 5; ++k) sample(id, "a1", 0, 0, "assigned", false);
  for (int k = 0; k < 20; ++k) sample(id, "a1", 0.02 * k, 0, "running", false);  // no input yet
  for (int k = 0; k < 20; ++k) sample(id, "a1", 0.4 + 0.02 * k, 0, "stopped", true);
  const json a = experiment_stats(store, id)["agents"]["a1"];
  EXPECT_TRUE(a["settled"].is_null()) << a.dump();
  EXPECT_TRUE(a["final_error"].is_null()) << a.dump();
  EXPECT_TRUE(a["settling_time"].is_null()) << a.dump();
  EXPECT_TRUE(a["rms_error_after_settling"].is_null()) << a.dump();
  EXPECT_EQ(a["samples"], 45);
  EXPECT_EQ(a.value("error_samples", -1), 0);
  ASSERT_TRUE(a.contains("no_data")) << a.dump();
  EXPECT_NE(a["no_data"].get<std::string>().find("never ran on its leader's data"),
            std::string::npos);
}

TEST_F(Stats, AgentWithoutSamplesSaysSo) {
  const std::int64_t id = experiment("live");
  sample(id, "a1", 0, 0.01, "running", true);
  const json st = experiment_stats(store, id);
  const json a2 = st["agents"]["a2"];  // an agent record, not one sample
  EXPECT_TRUE(a2["settled"].is_null()) << a2.dump();
  EXPECT_TRUE(a2["final_error"].is_null()) << a2.dump();
  EXPECT_EQ(a2["samples"], 0);
  EXPECT_EQ(a2.value("no_data", ""), "no samples");
  EXPECT_EQ(st["agents"]["a1"]["settled"], true);
  EXPECT_FALSE(st["agents"]["a1"].contains("no_data"));
}

// A robot stopped at the end reports e = 0: its final error is the last one the law saw.
TEST_F(Stats, StoppedSamplesDoNotMakeAnAgentSettled) {
  const std::int64_t id = experiment("live");
  for (int k = 0; k < 50; ++k) sample(id, "a1", 0.02 * k, 0.5, "running", true);  // never settled
  for (int k = 0; k < 10; ++k) sample(id, "a1", 1 + 0.02 * k, 0.3, "holding", true);
  for (int k = 0; k < 50; ++k) sample(id, "a1", 1.2 + 0.02 * k, 0, "stopped", true);
  const json a = experiment_stats(store, id)["agents"]["a1"];
  EXPECT_EQ(a["settled"], false) << a.dump();
  EXPECT_DOUBLE_EQ(a["final_error"].get<double>(), 0.3);
  EXPECT_EQ(a.value("error_samples", -1), 60);
  EXPECT_EQ(a["samples"], 110);
}

// Offline samples have no input latency; they carry the error all the same.
TEST_F(Stats, OfflineRunningSamplesCarryTheError) {
  const std::int64_t id = experiment("offline");
  for (int k = 0; k < 50; ++k) sample(id, "a1", 0.02 * k, k < 25 ? 0.2 : 0.01, "running", false);
  const json a = experiment_stats(store, id)["agents"]["a1"];
  EXPECT_EQ(a["settled"], true) << a.dump();
  EXPECT_DOUBLE_EQ(a["settling_time"].get<double>(), 0.02 * 24);
  EXPECT_DOUBLE_EQ(a["final_error"].get<double>(), 0.01);
  EXPECT_EQ(a.value("error_samples", -1), 50);
}

}  // namespace
}  // namespace testbed::db
