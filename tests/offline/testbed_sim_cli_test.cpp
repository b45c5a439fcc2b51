// testbed-sim as a user runs it: outputs, and bad input that writes nothing.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "scenario/scenario.h"
#include "sim/output_estimate.h"

namespace {

namespace fs = std::filesystem;
const std::string kBin = std::string(TESTBED_BINARY_DIR) + "/bin/testbed-sim";
const std::string kScenarios = std::string(TESTBED_SOURCE_DIR) + "/scenarios/";

struct Result {
  int code;
  std::string err;
};

// Runs testbed-sim with `args`, capturing stderr; killed after `guard_s` seconds (a hang
// guard: exit code 137).
Result run_sim(const std::string& args, int guard_s = 0) {
  const fs::path errfile =
      fs::temp_directory_path() / ("testbed_sim_err_" + std::to_string(::getpid()));
  const std::string cmd = (guard_s > 0 ? "timeout -s KILL " + std::to_string(guard_s) + " " : "") +
                          kBin + " " + args + " 2>" + errfile.string() + " >/dev/null";
  const int status = std::system(cmd.c_str());
  std::ifstream f(errfile);
  std::stringstream ss;
  ss << f.rdbuf();
  fs::remove(errfile);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ss.str()};
}

class SimCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("testbed_sim_cli_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }
  fs::path dir_;
};

TEST_F(SimCli, WritesSamplesSummaryAndPlot) {
  nlohmann::json j = nlohmann::json::parse(std::ifstream(kScenarios + "circle_pentagon.json"));
  j["duration"] = 2.0;
  const std::string sc = write("short.json", j.dump());
  const fs::path out = dir_ / "out";
  const Result r = run_sim(sc + " --out " + out.string() + " --plot");
  ASSERT_EQ(r.code, 0) << r.err;

  std::ifstream csv(out / "samples.csv");
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header, "t,agent,x,y,theta,v,omega,ex,ey,u1,u2,tau_r,tau_l");
  int rows = 0;
  std::string last;
  while (std::getline(csv, line)) ++rows, last = line;
  const int log_rate = j["log_rate"];
  EXPECT_EQ(rows, (2 * log_rate + 1) * 4);  // t = 0 .. duration inclusive, 4 agents
  EXPECT_EQ(last.substr(0, last.find(',')), "2");

  const auto summary = nlohmann::json::parse(std::ifstream(out / "summary.json"));
  ASSERT_EQ(summary["agents"].size(), 4u);
  for (const auto& a : summary["agents"]) {
    for (const char* k : {"final_error", "rms_error_second_half", "max_error_second_half",
                          "max_torque", "last_time_error_above_0_05"})
      EXPECT_TRUE(a.contains(k)) << k;
  }
  std::ifstream svg(out / "plot.svg");
  std::string first;
  std::getline(svg, first);
  EXPECT_NE(first.find("<svg"), std::string::npos);
}

TEST_F(SimCli, NumbersRoundTripExactly) {
  nlohmann::json j = nlohmann::json::parse(std::ifstream(kScenarios + "corner_tracking.json"));
  j["duration"] = 0.5;
  const fs::path out = dir_ / "out";
  ASSERT_EQ(run_sim(write("c.json", j.dump()) + " --out " + out.string()).code, 0);
  std::ifstream csv(out / "samples.csv");
  std::string line;
  std::getline(csv, line);
  std::getline(csv, line);
  std::getline(csv, line);  // second row: t = one log period
  std::stringstream ss(line);
  std::string cell;
  int n = 0;
  while (std::getline(ss, cell, ',')) {
    if (n++ == 1) continue;  // agent id
    const double v = std::stod(cell);
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    EXPECT_EQ(std::stod(buf), v);
  }
  EXPECT_EQ(n, 13);
}

TEST_F(SimCli, BadScenarioIsOneLineExitTwoAndWritesNothing) {
  nlohmann::json j = nlohmann::json::parse(std::ifstream(kScenarios + "circle_pentagon.json"));
  j["agents"][2]["offset"] = "wide";
  const std::string sc = write("scenario.json", j.dump());
  const fs::path out = dir_ / "out";
  const Result r = run_sim(sc + " --out " + out.string() + " --plot");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, sc + ": agents[2].offset: expected [Lxoff, Lyoff]\n");
  EXPECT_FALSE(fs::exists(out));
}

// Issue 12, item 8: finite but absurd values ran, and exited 0 with null results.
TEST_F(SimCli, AbsurdValuesAreBadInputExitTwo) {
  const nlohmann::json base =
      nlohmann::json::parse(std::ifstream(kScenarios + "circle_pentagon.json"));
  struct Case {
    const char* pointer;
    double value;
    const char* message;
  };
  const Case cases[] = {
      {"/gains/Ke", 1e300, "gains.Ke: must be in 0.001..1000 1/s (got 1e+300)"},
      {"/reference/speed", 1e300, "reference.speed: must be in 0..20 m/s (got 1e+300)"},
      {"/agents/0/offset/1", 1e300, "agents[0].offset: Lyoff must be in -100..100 m (got 1e+300)"},
      {"/stop_timeout", 1e300, "stop_timeout: must be in 0.001..2 s (got 1e+300)"},
      {"/control_rate", 70000, "control_rate: must be in 1..10000 (got 70000)"},
  };
  for (const Case& c : cases) {
    nlohmann::json j = base;
    j[nlohmann::json::json_pointer(c.pointer)] = c.value;
    const std::string sc = write("absurd.json", j.dump());
    const fs::path out = dir_ / "out";
    const Result r = run_sim(sc + " --out " + out.string());
    EXPECT_EQ(r.code, 2) << c.pointer;
    EXPECT_EQ(r.err, sc + ": " + c.message + "\n") << c.pointer;
    EXPECT_FALSE(fs::exists(out)) << c.pointer;
  }
}

// Within every bound, a run can still diverge numerically (gains far above what a 1 Hz loop
// can take, a plant too stiff for its RK4 step): an error with a message, never exit 0
// with null results.
TEST_F(SimCli, ADivergedRunIsAnErrorNotNullResults) {
  nlohmann::json j = nlohmann::json::parse(R"({
    "name": "diverges", "duration": 100, "control_rate": 1,
    "gains": {"Ke": 1000, "Kz": 1000},
    "robots": {"stiff": {"m": 0.01, "J": 1e-6, "eta": 10000, "gamma": 10000, "l": 0.2, "r": 0.1}},
    "reference": {"type": "circle", "speed": 0.5, "turn_rate": 0.1},
    "agents": [{"id": "a1", "robot": "stiff", "leader": "reference", "start": [0.3, -1.5, 0],
                "offset": [0.5, 0.8]}]
  })");
  const std::string sc = write("diverges.json", j.dump());
  const fs::path out = dir_ / "out";
  const Result r = run_sim(sc + " --out " + out.string() + " --quiet");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("diverges.json: agents[0] (a1): "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("is not finite: the run diverged"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out / "summary.json"));
}

TEST_F(SimCli, UsageErrors) {
  const fs::path out = dir_ / "out";
  EXPECT_EQ(run_sim("").code, 2);
  EXPECT_EQ(run_sim(kScenarios + "circle_pentagon.json").code, 2);  // no --out
  const Result r =
      run_sim(kScenarios + "circle_pentagon.json --out " + out.string() + " --frobnicate");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            "testbed-sim: error: The following argument was not expected: --frobnicate\n"
            "Run with --help for more information.\n");
  const Result missing = run_sim((dir_ / "nope.json").string() + " --out " + out.string());
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.err.find("nope.json: cannot read file"), std::string::npos) << missing.err;
  const Result syntax = run_sim(write("broken.json", "{\"name\": ") + " --out " + out.string());
  EXPECT_EQ(syntax.code, 2);
  EXPECT_NE(syntax.err.find("broken.json: "), std::string::npos) << syntax.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(run_sim("--help").code, 0);
}

// Issue 12.14: 10^7 s of the pentagon would write ~1 TB; refused before anything is written.
TEST_F(SimCli, ARunPastMaxOutputIsRefusedAndWritesNothing) {
  nlohmann::json j = nlohmann::json::parse(std::ifstream(kScenarios + "circle_pentagon.json"));
  j["duration"] = 1e7;
  const std::string sc = write("long.json", j.dump());
  const fs::path out = dir_ / "out", db = dir_ / "store.db";
  const Result r = run_sim(sc + " --out " + out.string() + " --plot --db " + db.string(), 30);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;  // one line
  EXPECT_EQ(r.err.rfind("testbed-sim: the outputs would take about ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("TB"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("over the 2.0 GB limit"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--max-output"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(db));
}

TEST_F(SimCli, MaxOutputRaisesTheLimit) {
  // 2 s of the pentagon with a plot: ~0.5 MB, over 100K, within 10M.
  nlohmann::json j = nlohmann::json::parse(std::ifstream(kScenarios + "circle_pentagon.json"));
  j["duration"] = 2.0;
  const std::string sc = write("short.json", j.dump());
  const fs::path out = dir_ / "out";
  const Result refused = run_sim(sc + " --out " + out.string() + " --plot --max-output 100K", 30);
  EXPECT_EQ(refused.code, 2) << refused.err;
  EXPECT_NE(refused.err.find("over the 100 kB limit"), std::string::npos) << refused.err;
  EXPECT_FALSE(fs::exists(out));
  const Result ok = run_sim(sc + " --out " + out.string() + " --plot --max-output 10M", 30);
  ASSERT_EQ(ok.code, 0) << ok.err;
  EXPECT_EQ(ok.err.rfind("testbed-sim: writing about ", 0), 0u) << ok.err;  // said beforehand
  EXPECT_TRUE(fs::exists(out / "samples.csv"));
  EXPECT_TRUE(fs::exists(out / "plot.svg"));
}

TEST_F(SimCli, ARunPastTheFreeSpaceIsRefusedAndWritesNothing) {
  // Allowed by --max-output, but ~100 TB (10 kHz, the largest rate): no disk here has that free.
  nlohmann::json j = nlohmann::json::parse(std::ifstream(kScenarios + "circle_pentagon.json"));
  j["duration"] = 1e7;
  j["control_rate"] = 10000;
  j["log_rate"] = 10000;
  const std::string sc = write("huge.json", j.dump());
  const fs::path out = dir_ / "out" / "deeper", db = dir_ / "store.db";
  const Result r =
      run_sim(sc + " --out " + out.string() + " --db " + db.string() + " --max-output 15E", 30);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(r.err.rfind("testbed-sim: --out " + out.string() + ": ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(" free on its file system, the outputs need about "), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
  EXPECT_FALSE(fs::exists(db));
}

TEST_F(SimCli, BadMaxOutputIsAUsageError) {
  const fs::path out = dir_ / "out";
  for (const char* bad : {"lots", "-5M", "10X"}) {
    const Result r =
        run_sim(kScenarios + "corner_tracking.json --out " + out.string() + " --max-output " + bad);
    EXPECT_EQ(r.code, 2) << bad;
    EXPECT_EQ(
        r.err.rfind(std::string("testbed-sim: error: --max-output: expected a size such as 500M, "
                                "10G or 2000000 (got '") +
                        bad + "')\n",
                    0),
        0u)
        << r.err;
  }
  EXPECT_EQ(
      run_sim(kScenarios + "corner_tracking.json --out " + out.string() + " --max-output").code, 2);
  EXPECT_FALSE(fs::exists(out));
}

// The estimate testbed-sim goes by, against the files it then writes.
TEST_F(SimCli, TheEstimateIsCloseToWhatIsWritten) {
  const std::string sc = kScenarios + "circle_pentagon.json";
  const fs::path out = dir_ / "out", db = dir_ / "store.db";
  const Result r =
      run_sim(sc + " --out " + out.string() + " --plot --db " + db.string() + " --quiet", 120);
  ASSERT_EQ(r.code, 0) << r.err;
  using namespace testbed::sim;
  const OutputEstimate e =
      estimate_outputs(testbed::scenario::load_scenario_file(sc), {true, true, true});
  const double csv = static_cast<double>(fs::file_size(out / "samples.csv"));
  EXPECT_NEAR(static_cast<double>(e.csv_bytes) / csv, 1.0, 0.10) << csv;
  EXPECT_LE(fs::file_size(out / "plot.svg"), e.plot_bytes);
  EXPECT_LE(fs::file_size(out / "summary.json"), e.summary_bytes);
  std::uintmax_t store = fs::file_size(db);
  for (const char* tail : {"-wal", "-shm"})
    if (fs::exists(db.string() + tail)) store += fs::file_size(db.string() + tail);
  EXPECT_NEAR(static_cast<double>(e.store_bytes) / static_cast<double>(store), 1.0, 0.25) << store;
}

}  // namespace
