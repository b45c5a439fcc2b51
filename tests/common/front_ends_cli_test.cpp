// Every command-line front end parses its arguments the same way (common/cli.h): --help
// prints the usage on stdout, names the options and exits 0; an unknown option and a bad
// value print one line `NAME: error: ...` and a hint on stderr, exit 2 and start nothing.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

struct Result {
  int code = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

const fs::path kBin = fs::path(TESTBED_BINARY_DIR) / "bin";

// Runs `tool args` (killed after 20 s: a hang guard, exit 137) in a fresh folder.
Result run(const std::string& tool, const std::string& args) {
  const fs::path dir =
      fs::temp_directory_path() / ("testbed_front_ends_" + std::to_string(::getpid()) + "_" + tool);
  fs::create_directories(dir);
  const std::string cmd = "cd " + dir.string() + " && timeout -s KILL 20 " +
                          (kBin / tool).string() + " " + args + " >out 2>err </dev/null";
  const int status = std::system(cmd.c_str());
  Result r{WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(dir / "out"), slurp(dir / "err")};
  fs::remove_all(dir);
  return r;
}

struct FrontEnd {
  std::string tool;
  std::vector<std::string> options;  // --help names each
  std::string bad_value;             // arguments with one bad value
  std::string bad_message;           // its message, after "NAME: error: "
  std::string before = "";           // arguments a usage needs before an unknown option
};

void PrintTo(const FrontEnd& f, std::ostream* os) { *os << f.tool; }

std::string usage_error(const std::string& tool, const std::string& message) {
  return tool + ": error: " + message + "\nRun with --help for more information.\n";
}

class FrontEnds : public testing::TestWithParam<FrontEnd> {
 protected:
  void SetUp() override {
    if (!fs::exists(kBin / GetParam().tool))
      GTEST_SKIP() << GetParam().tool << " is not built (bench/ needs Google Benchmark)";
  }
};

TEST_P(FrontEnds, HelpNamesTheOptionsOnStdoutAndExitsZero) {
  const FrontEnd& f = GetParam();
  const Result r = run(f.tool, "--help");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(r.out.rfind(f.tool + ": ", 0), 0u) << r.out;  // says what it is first
  EXPECT_NE(r.out.find("Usage: " + f.tool), std::string::npos) << r.out;
  for (const std::string& o : f.options) EXPECT_NE(r.out.find(o), std::string::npos) << o;
}

TEST_P(FrontEnds, AnUnknownOptionExitsTwoInTheCommonFormat) {
  const FrontEnd& f = GetParam();
  const Result r = run(f.tool, f.before + "--frobnicate");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err, usage_error(f.tool, "The following argument was not expected: --frobnicate"));
}

TEST_P(FrontEnds, ABadValueExitsTwoWithItsMessage) {
  const FrontEnd& f = GetParam();
  const Result r = run(f.tool, f.bad_value);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err, usage_error(f.tool, f.bad_message));
}

TEST_P(FrontEnds, AMissingValueExitsTwoInTheCommonFormat) {
  const FrontEnd& f = GetParam();
  // The bad value's option, last and without its value.
  const std::string args = f.bad_value.substr(0, f.bad_value.rfind(' '));
  const Result r = run(f.tool, args);
  EXPECT_EQ(r.code, 2) << args;
  EXPECT_EQ(r.err.rfind(f.tool + ": error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("\nRun with --help for more information.\n"), std::string::npos) << r.err;
}

INSTANTIATE_TEST_SUITE_P(
    All, FrontEnds,
    testing::Values(
        FrontEnd{"testbed-server",
                 {"--bind", "--udp-port", "--http-port", "--time-scale", "--run", "--db",
                  "--ws-rate", "--web", "--scenarios", "--token-file", "--allow-origin", "--key",
                  "--quiet", "Exit codes"},
                 "--udp-port 65536",
                 "--udp-port: expected a port 0..65535 (got '65536')"},
        FrontEnd{"testbed-estop",
                 {"--server", "--robot", "--key", "--timeout", "--quiet", "Exit codes"},
                 "--timeout 61",
                 "--timeout: expected seconds in [0.1, 60] (got '61')"},
        FrontEnd{"testbed-robot",
                 {"--name", "--server", "--plant", "--robot", "--control-rate", "--report-rate",
                  "--fleet", "--name-prefix", "--key", "--port", "--quiet", "Exit codes"},
                 "--name a1 --server 127.0.0.1:47800 --control-rate 0",
                 "--control-rate: expected a whole number in 1..10000 (got '0')"},
        FrontEnd{"testbed-board-emu",
                 {"--robot", "--start", "--ticks", "--link", "--control", "--status-every",
                  "--duration", "--crc-errors", "--drop-frames", "--stall-after", "--stall-for",
                  "--unplug-after", "--unplug-for", "Exit codes"},
                 "--drop-frames 1.5",
                 "--drop-frames: expected a probability in 0..1 (got '1.5')"},
        FrontEnd{"testbed-db",
                 {"--db", "--json", "list", "show", "export", "stats", "compare", "note", "tag",
                  "identify", "Exit codes"},
                 "list --limit 0",
                 "--limit: expected an experiment id (a positive whole number), got '0'"},
        FrontEnd{"testbed-sim",
                 {"--out", "--plot", "--db", "--max-output", "--quiet", "Exit codes"},
                 "s.json --out o --max-output 10X",
                 "--max-output: expected a size such as 500M, 10G or 2000000 (got '10X')",
                 "s.json --out o "},
        FrontEnd{"testbed-netem",
                 {"--listen", "--server", "--seed", "--up", "--down", "--both", "--loss", "--delay",
                  "--jitter", "--duplicate", "--reorder", "--reorder-gap", "--outage",
                  "--signal-outage", "--stdin", "Exit codes"},
                 "--listen 127.0.0.1:0 --server 127.0.0.1:47800 --loss 101",
                 "--loss: expected a percentage in [0, 100] (got 101)"},
        FrontEnd{"bench-udp-pingpong",
                 {"--round-trips", "--warmup", "--size", "--busy-poll"},
                 "--size 1201",
                 "--size: expected a whole number in 1..1200 (got '1201')"},
        FrontEnd{"bench-roundtrip-summary",
                 {"--prefix", "--period-us", "--floor-us"},
                 "--prefix r --period-us -1",
                 "--period-us: expected microseconds > 0 (got '-1')",
                 "--prefix r "},
        FrontEnd{"bench-store",
                 {"--reps", "--samples", "--export-samples"},
                 "--reps x",
                 "--reps: expected a whole number in 1..100000000 (got 'x')"},
        FrontEnd{"bench-ws-fanout",
                 {"--port", "--host", "--clients", "--seconds", "--warmup"},
                 "--port 1 --clients 65",
                 "--clients: expected a whole number in 1..64 (got '65')",
                 "--port 1 "}),
    [](const testing::TestParamInfo<FrontEnd>& info) {
      std::string name;
      for (const char c : info.param.tool) name += c == '-' ? '_' : c;
      return name;
    });

}  // namespace
