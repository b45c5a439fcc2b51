// The harness itself (harness.h): a child process whose stderr holds a sanitizer report
// fails the test that started it, so `./testbed test --sanitize` cannot pass over a
// finding in testbed-server or testbed-robot; a clean child does not.
#include "tests/integration/harness.h"

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

namespace testbed::it {
namespace {

// A child that prints what a sanitizer would, then exits as the sanitizer would make it.
void run_child(const std::string& stderr_text, int code) {
  const fs::path dir = fs::temp_directory_path() / ("testbed_harness_" + std::to_string(getpid()));
  fs::create_directories(dir);
  {
    Process p(
        {"/bin/sh", "-c", "printf '%s\\n' \"$0\" >&2; exit " + std::to_string(code), stderr_text},
        dir, "child");
    EXPECT_EQ(p.wait_exit(), code);
  }  // the report, if any, is seen here
  fs::remove_all(dir);
}

TEST(Harness, AnAddressSanitizerReportInAChildFailsTheTest) {
  EXPECT_NONFATAL_FAILURE(
      run_child("==123==ERROR: AddressSanitizer: heap-use-after-free on address 0x6020", 1),
      "has a sanitizer report");
}

TEST(Harness, UndefinedBehaviourLeaksAndRacesInAChildFailTheTest) {
  EXPECT_NONFATAL_FAILURE(
      run_child("server/hub.cpp:88:3: runtime error: signed integer overflow", 1),
      "runtime error: signed integer overflow");
  EXPECT_NONFATAL_FAILURE(run_child("==7==ERROR: LeakSanitizer: detected memory leaks", 23),
                          "LeakSanitizer");
  EXPECT_NONFATAL_FAILURE(run_child("WARNING: ThreadSanitizer: data race (pid=9)", 66),
                          "ThreadSanitizer");
}

TEST(Harness, AChildWithoutAReportPasses) {
  run_child("testbed-server: experiment 1: created", 0);
  EXPECT_EQ(sanitizer_report("no error here\nruntime: fine\n"), "");
}

TEST(Harness, StopEndsAChildWithSigtermFirst) {
  Testbed tb("harness_stop");
  Process p({"/bin/sh", "-c", "trap 'exit 7' TERM; echo ready; while :; do sleep 0.05; done"},
            tb.dir(), "child");
  p.wait_for_output(std::regex("ready"));
  EXPECT_EQ(p.stop(), 7);  // its own exit on SIGTERM, not SIGKILL's 137
}

}  // namespace
}  // namespace testbed::it
