// common/cli: the one usage-error format, --help, and the shared range checks, on an
// in-process CLI11 app.
#include "common/cli.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace testbed::cli {
namespace {

// Parses `args` into an app with a few options; returns cli::exit()'s code, or -1 when
// parsing went through.
struct Parsed {
  int code = -1;
  std::string out, err;
  int port = 0;
  double rate = 0;
  std::vector<std::string> list;
};

Parsed run(std::vector<std::string> args) {
  Parsed r;
  CLI::App app{"a test front end", "testbed-x"};
  setup(app, "FOOTER");
  app.add_option("--port", r.port, "a port")->check(whole_in(0, 65535, "expected a port 0..65535"));
  app.add_option("--rate", r.rate, "a rate")
      ->check(number_in(1, 100, "expected a rate in [1, 100] Hz"));
  cli::repeatable(app.add_option("--item", r.list, "repeatable"));
  args.insert(args.begin(), "testbed-x");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  try {
    app.parse(static_cast<int>(argv.size()), argv.data());
    if (r.port == 13) throw UsageError("--port 13: unlucky");  // a check after parse()
  } catch (const CLI::Error& e) {
    r.code = exit(app, e);
  }
  r.out = testing::internal::GetCapturedStdout();
  r.err = testing::internal::GetCapturedStderr();
  return r;
}

std::string usage_error(const std::string& message) {
  return "testbed-x: error: " + message + "\nRun with --help for more information.\n";
}

TEST(Cli, HelpGoesToStdoutAndExitsZero) {
  const Parsed r = run({"--help"});
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.err, "");
  EXPECT_NE(r.out.find("Usage: testbed-x"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--port"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("FOOTER"), std::string::npos) << r.out;
  EXPECT_EQ(run({"-h"}).code, 0);
}

TEST(Cli, GoodValuesGoThrough) {
  const Parsed r = run({"--port", "0", "--rate", "1e2", "--item", "a", "--item", "b"});
  EXPECT_EQ(r.code, -1) << r.err;
  EXPECT_EQ(r.rate, 100);
  EXPECT_EQ(r.list, (std::vector<std::string>{"a", "b"}));
}

TEST(Cli, ARepeatedOptionsLastValueWins) {
  const Parsed r = run({"--port", "1", "--port", "2"});
  EXPECT_EQ(r.code, -1) << r.err;
  EXPECT_EQ(r.port, 2);
}

TEST(Cli, AnUnknownOptionIsOneLineAndAHintWithExitTwo) {
  const Parsed r = run({"--frobnicate"});
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.out, "");
  // CLI11 names the program itself in this one: not twice.
  EXPECT_EQ(r.err, usage_error("The following argument was not expected: --frobnicate"));
}

TEST(Cli, BadValuesKeepTheirMessagesWithTheOptionsName) {
  EXPECT_EQ(run({"--port", "65536"}).err,
            usage_error("--port: expected a port 0..65535 (got '65536')"));
  EXPECT_EQ(run({"--port", "1.5"}).err,
            usage_error("--port: expected a port 0..65535 (got '1.5')"));
  EXPECT_EQ(run({"--port", " 1"}).err, usage_error("--port: expected a port 0..65535 (got ' 1')"));
  EXPECT_EQ(run({"--rate", "0.5"}).err,
            usage_error("--rate: expected a rate in [1, 100] Hz (got '0.5')"));
  EXPECT_EQ(run({"--rate", "nan"}).err,
            usage_error("--rate: expected a rate in [1, 100] Hz (got 'nan')"));
  EXPECT_EQ(run({"--rate", "50x"}).code, 2);
  EXPECT_EQ(run({"--port"}).code, 2);  // no value
}

TEST(Cli, AUsageErrorAfterParsingHasTheSameFormat) {
  const Parsed r = run({"--port", "13"});
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, usage_error("--port 13: unlucky"));
}

TEST(Cli, NumberInTakesTheWholeRangeAndNothingPast) {
  const CLI::Validator v =
      number_in(std::nextafter(0.0, 1.0), 1000, "expected a number in (0, 1000]");
  for (std::string ok : {"1000", "1e-300", "0.001"}) EXPECT_EQ(v(ok), "") << ok;
  for (std::string bad : {"0", "-1", "1000.0001", "inf", "", "1,5"}) EXPECT_NE(v(bad), "") << bad;
  const CLI::Validator w = whole_in(-3, 3);
  std::string x = "-3";
  EXPECT_EQ(w(x), "");
  x = "4";
  EXPECT_EQ(w(x), "expected a whole number in -3..3 (got '4')");
}

}  // namespace
}  // namespace testbed::cli
