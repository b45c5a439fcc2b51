// Tests of sim/output_estimate.*: what testbed-sim will write, known before it runs, and
// the refusals past --max-output or the free space (issue 12.14).
#include "sim/output_estimate.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <functional>
#include <string>

#include "sim/outputs.h"
#include "sim/simulator.h"

namespace testbed::sim {
namespace {

namespace fs = std::filesystem;
const std::string kScenarios = std::string(TESTBED_SOURCE_DIR) + "/scenarios/";
const OutputPlan kDirOnly{true, false, false};
const OutputPlan kEverything{true, true, true};

scenario::Scenario scenario(const std::string& file, double duration) {
  nlohmann::json j = scenario::load_scenario_file(kScenarios + file).source_json;
  j["duration"] = duration;
  return scenario::parse_scenario(j, file);
}

TEST(OutputEstimate, RowsAreTheLoggedTicksOfEveryAgent) {
  for (const char* file : {"circle_pentagon.json", "experiment_circle.json"}) {
    const scenario::Scenario sc = scenario(file, 3.0);
    long logged = 0;
    Simulator sim(sc);
    sim.run([&](const AgentTick&) { ++logged; });
    const OutputEstimate e = estimate_outputs(sc, kDirOnly);
    EXPECT_EQ(e.rows, logged) << file;
    EXPECT_EQ(e.log_ticks * static_cast<long>(sc.agents.size()), logged) << file;
  }
}

TEST(OutputEstimate, SamplesCsvBytesWithinTenPercentOfTheFileWritten) {
  const fs::path csv =
      fs::temp_directory_path() / ("output_estimate_test_" + std::to_string(::getpid()) + ".csv");
  for (const char* file :
       {"circle_pentagon.json", "circle_pentagon_odometry.json", "corner_tracking.json",
        "experiment_circle.json", "experiment_lemniscate.json", "lemniscate_wedge.json"}) {
    const scenario::Scenario sc = scenario::load_scenario_file(kScenarios + file);
    {
      CsvSampleWriter w(csv.string(), sc);
      Simulator sim(sc);
      sim.run([&](const AgentTick& k) { w.write(k); });
      w.close();
    }
    const double written = static_cast<double>(fs::file_size(csv));
    const double estimated = static_cast<double>(estimate_outputs(sc, kDirOnly).csv_bytes);
    EXPECT_NEAR(estimated / written, 1.0, 0.10) << file << ": " << written << " B written";
  }
  fs::remove(csv);
}

TEST(OutputEstimate, OnlyWhatThePlanWrites) {
  const scenario::Scenario sc = scenario("circle_pentagon.json", 10.0);
  const OutputEstimate store_only = estimate_outputs(sc, {false, false, true});
  EXPECT_EQ(store_only.dir_bytes(), 0u);
  EXPECT_GT(store_only.store_bytes, 0u);
  const OutputEstimate all = estimate_outputs(sc, kEverything);
  EXPECT_GT(all.plot_bytes, 0u);
  EXPECT_GT(all.summary_bytes, 0u);
  EXPECT_EQ(all.total(), all.csv_bytes + all.summary_bytes + all.plot_bytes + all.store_bytes);
  EXPECT_EQ(describe(store_only, {false, false, true}).find("samples.csv"), std::string::npos);
  EXPECT_NE(describe(all, kEverything).find("plot.svg"), std::string::npos);
}

TEST(OutputEstimate, TheLongestScenarioIsEstimatedWithoutOverflow) {
  // 10^7 s, every tick of 10 kHz (the largest rate) logged, 1 agent: 10^11 rows, ~2.5e13
  // bytes. The circle: a corner's reference over 10^7 s passes the 20 m/s speed bound.
  nlohmann::json j = scenario::load_scenario_file(kScenarios + "circle_pentagon.json").source_json;
  j["agents"] = nlohmann::json::array({j["agents"][0]});
  j["duration"] = 1e7;
  j["control_rate"] = 10000;
  j["log_rate"] = 10000;
  const OutputEstimate e = estimate_outputs(scenario::parse_scenario(j, "long"), kEverything);
  EXPECT_EQ(e.rows, 100'000'000'001);
  EXPECT_GT(e.csv_bytes, 2e13);
  EXPECT_LT(e.csv_bytes, 3e13);
}

TEST(OutputEstimate, TheIssuesRunIsOverTheDefaultLimit) {
  // Issue 12.14: 1 agent, 10^7 s, control 100 Hz, log 50 Hz: 5e8 rows of ~250 bytes.
  nlohmann::json j = scenario::load_scenario_file(kScenarios + "circle_pentagon.json").source_json;
  j["agents"] = nlohmann::json::array({j["agents"][0]});
  j["duration"] = 1e7;
  j["control_rate"] = 100;
  j["log_rate"] = 50;
  const scenario::Scenario sc = scenario::parse_scenario(j, "issue");
  const OutputEstimate e = estimate_outputs(sc, {true, true, false});
  EXPECT_GT(e.csv_bytes, 110e9);
  EXPECT_LT(e.csv_bytes, 130e9);
  const auto refusal = over_limit(e, {true, true, false}, kDefaultMaxOutput);
  ASSERT_TRUE(refusal);
  EXPECT_EQ(refusal->find('\n'), std::string::npos);
  EXPECT_NE(refusal->find("--max-output"), std::string::npos) << *refusal;
  EXPECT_NE(refusal->find(format_size(e.total())), std::string::npos) << *refusal;
  EXPECT_NE(refusal->find("2.0 GB limit"), std::string::npos) << *refusal;
  EXPECT_FALSE(over_limit(e, {true, true, false}, e.total()));
  // The flag it suggests lets the run through.
  const auto at = refusal->find("e.g. --max-output ") + 18;
  const auto suggested = parse_size(refusal->substr(at, refusal->find(')', at) - at));
  ASSERT_TRUE(suggested) << *refusal;
  EXPECT_FALSE(over_limit(e, {true, true, false}, *suggested)) << *refusal;
}

TEST(OutputEstimate, ParsesSizesWithSuffixes) {
  EXPECT_EQ(parse_size("2000000"), 2'000'000u);
  EXPECT_EQ(parse_size("500M"), 500'000'000u);
  EXPECT_EQ(parse_size("10G"), 10'000'000'000u);
  EXPECT_EQ(parse_size("10GB"), 10'000'000'000u);
  EXPECT_EQ(parse_size("1.5k"), 1500u);
  EXPECT_EQ(parse_size("64K"), 64'000u);
  EXPECT_EQ(parse_size("1Ki"), 1024u);
  EXPECT_EQ(parse_size("2GiB"), 2ull << 30);
  EXPECT_EQ(parse_size("3T"), 3'000'000'000'000u);
  EXPECT_EQ(parse_size("1P"), 1'000'000'000'000'000u);
  EXPECT_EQ(parse_size("0"), 0u);
  EXPECT_EQ(parse_size("12B"), 12u);
  for (const char* bad : {"", "G", "-1G", "10X", "10GG", "1e9", " 10G", "10G ", "nan", "20000P"})
    EXPECT_FALSE(parse_size(bad)) << bad;
}

TEST(OutputEstimate, FormatsSizes) {
  EXPECT_EQ(format_size(0), "0 B");
  EXPECT_EQ(format_size(999), "999 B");
  EXPECT_EQ(format_size(1500), "1.5 kB");
  EXPECT_EQ(format_size(2'000'000'000), "2.0 GB");
  EXPECT_EQ(format_size(105'300'000'000), "105 GB");
  EXPECT_EQ(format_size(999'700'000), "1.0 GB");
}

TEST(OutputEstimate, FreeSpaceIsCheckedPerFileSystemWithNeedsAddedUp) {
  // The folder and the store on one file system: 60 + 50 > 100 free.
  const auto refusal = short_of_space({{"--out out", 60, 7, 100}, {"--db t.db", 50, 7, 100}});
  ASSERT_TRUE(refusal);
  EXPECT_EQ(refusal->rfind("--out out: 100 B free", 0), 0u) << *refusal;
  EXPECT_NE(refusal->find("need about 110 B"), std::string::npos) << *refusal;
  // On two file systems each fits.
  EXPECT_FALSE(short_of_space({{"--out out", 60, 7, 100}, {"--db t.db", 50, 8, 100}}));
  EXPECT_FALSE(short_of_space({}));
}

}  // namespace
}  // namespace testbed::sim
