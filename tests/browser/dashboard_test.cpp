// Browser tests of the dashboard (ctest label `browser`): a real testbed-server with four
// simulated robot daemons on loopback, and headless Chromium driven by playwright-core
// (tests/browser/dashboard.mjs) against the page it serves. Each test saves screenshots
// under build/test-artifacts/browser/. The server's state is checked through its API,
// by the script while it clicks and here afterwards. The page is opened with the
// server's token in its address (#token=...), as testbed-server prints it, except in
// the case that checks what the page does without it.
#include <gtest/gtest.h>

#include <cmath>

#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

const fs::path kArtifacts = fs::path(TESTBED_BINARY_DIR) / "test-artifacts" / "browser";

class Dashboard : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* p : {"/usr/bin/chromium", TESTBED_SOURCE_DIR "/web/node_modules/playwright-core/package.json",
                          TESTBED_SOURCE_DIR "/web/node_modules/uplot/dist/uPlot.iife.min.js"})
      ASSERT_TRUE(fs::exists(p)) << p << " is missing: ./testbed test installs Chromium and the npm packages";
    // The scenarios the page offers: the paper's pentagon, long enough to watch, and a
    // short one that finishes within a few seconds at the test's time scale.
    const fs::path dir = bed_.dir() / "scenarios";
    fs::create_directories(dir);
    // Time scale 2 and a 200 Hz loop keep the daemons well inside their deadlines on a
    // busy 2-core machine (the page is under test here, not the control loop).
    nlohmann::json pentagon = load_json(source("scenarios/circle_pentagon.json"));
    pentagon["name"] = "browser-pentagon";
    pentagon["duration"] = 120.0;
    pentagon["control_rate"] = 200;
    pentagon["log_rate"] = 50;
    std::ofstream(dir / "browser_pentagon.json") << pentagon.dump(2);
    pentagon["name"] = "browser-short";
    pentagon["duration"] = 8.0;
    std::ofstream(dir / "browser_short.json") << pentagon.dump(2);
    bed_.start_server({"--time-scale", "2", "--web", source("web"), "--scenarios", dir.string(), "--quiet"});
    robots_ = std::make_unique<Process>(
        std::vector<std::string>{bin("testbed-robot"), "--fleet", "4", "--name-prefix", "a", "--server",
                                 "127.0.0.1:" + std::to_string(bed_.udp_port())},
        bed_.dir(), "robots");
    ASSERT_TRUE(eventually([&] { return bed_.get("/api/robots").body.size() == 4; })) << robots_->err();
  }

  // Runs one case of dashboard.mjs; its output is printed when it fails.
  void run_case(const std::string& name) {
    Process node({"/usr/bin/env", "node", source("tests/browser/dashboard.mjs"), "--base",
                  "http://127.0.0.1:" + std::to_string(bed_.http_port()), "--token", bed_.token(),
                  "--case", name, "--artifacts", kArtifacts.string()},
                 bed_.dir(), "node_" + name);
    const int status = node.wait_exit(std::chrono::seconds(150));
    EXPECT_EQ(status, 0) << "dashboard.mjs --case " << name << " (exit " << status << ")\n"
                         << node.out() << node.err() << "\nserver log:\n" << bed_.server().err();
    ASSERT_TRUE(bed_.server().running()) << bed_.server().err();
  }

  Testbed bed_{"browser_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name())};
  std::unique_ptr<Process> robots_;
};

TEST_F(Dashboard, LiveViewShowsFourMovingRobotsWithoutConsoleErrors) { run_case("live"); }

TEST_F(Dashboard, CreateStartStopChangeTheServersExperiment) {
  run_case("control");
  const auto list = bed_.get("/api/experiments").body;
  ASSERT_EQ(list["total"], 1);
  EXPECT_EQ(list["experiments"][0]["status"], "stopped");
}

TEST_F(Dashboard, EstopKeyBringsEveryRobotToRest) {
  run_case("estop");
  for (const auto& r : bed_.get("/api/robots").body) {
    EXPECT_EQ(r["state"]["mode"], "estopped") << r["name"];
    EXPECT_LT(std::abs(r["state"]["v"].get<double>()), 1e-3) << r["name"];
  }
}

TEST_F(Dashboard, HistoryReplayAndComparison) { run_case("history"); }

TEST_F(Dashboard, WithoutTheTokenTheLiveViewWorksAndCreateAsksForIt) {
  run_case("notoken");
  const auto list = bed_.get("/api/experiments").body;
  ASSERT_EQ(list["total"], 1) << "created once, after the token was pasted";
}

}  // namespace
}  // namespace testbed::it
