// testbed-db as a user runs it: every command, a missing id, and bad parameters.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "db/store.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kBin = std::string(TESTBED_BINARY_DIR) + "/bin/";
const std::string kScenarios = std::string(TESTBED_SOURCE_DIR) + "/scenarios/";

struct CliResult {
  int code;
  std::string out, err;
};

class DbCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("testbed_db_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    db_ = (dir_ / "t.db").string();
    // Two offline runs of short scenarios: experiments 1 and 2.
    for (const char* name : {"circle_pentagon.json", "experiment_circle.json"}) {
      json j = json::parse(std::ifstream(kScenarios + name));
      j["duration"] = 4.0;
      const std::string f = (dir_ / name).string();
      std::ofstream(f) << j.dump();
      ASSERT_EQ(run("testbed-sim", f + " --db " + db_ + " --quiet").code, 0);
    }
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static CliResult run(const std::string& tool, const std::string& args) {
    const std::string out = (dir_ / "out.txt").string(), err = (dir_ / "err.txt").string();
    const int st = std::system((kBin + tool + " " + args + " >" + out + " 2>" + err).c_str());
    auto slurp = [](const std::string& p) {
      std::ifstream f(p);
      std::stringstream ss;
      ss << f.rdbuf();
      return ss.str();
    };
    return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, slurp(out), slurp(err)};
  }
  static CliResult db(const std::string& args) { return run("testbed-db", "--db " + db_ + " " + args); }

  static fs::path dir_;
  static std::string db_;
};
fs::path DbCli::dir_;
std::string DbCli::db_;

TEST_F(DbCli, ListShowsBothRunsNewestFirst) {
  const CliResult r = db("list");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_LT(r.out.find("experiment-circle"), r.out.find("circle-pentagon"));
  const CliResult j = db("list --json");
  ASSERT_EQ(j.code, 0);
  const json list = json::parse(j.out);
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0]["id"], 2);
  EXPECT_EQ(list[1]["kind"], "offline");
  EXPECT_EQ(list[1]["status"], "finished");
  EXPECT_EQ(list[1]["agents"], 4);
  EXPECT_EQ(json::parse(db("list --json --limit 1 --offset 1").out)[0]["id"], 1);
}

TEST_F(DbCli, ShowHasAgentsAndEvents) {
  const json j = json::parse(db("--json show 1").out);
  EXPECT_EQ(j["name"], "circle-pentagon");
  EXPECT_EQ(j["agents"].size(), 4u);
  EXPECT_EQ(j["agents"][0]["samples"], 401);  // 4 s at 100 Hz, both ends
  EXPECT_EQ(j["scenario"]["duration"], 4.0);
  EXPECT_FALSE(j["events"].empty());
  EXPECT_EQ(db("show 1").code, 0);
}

TEST_F(DbCli, ExportUsesTheSamplesCsvColumns) {
  const std::string out = (dir_ / "a3.csv").string();
  ASSERT_EQ(db("export 1 --agent a3 --out " + out).code, 0);
  std::ifstream f(out);
  std::string header, line;
  std::getline(f, header);
  EXPECT_EQ(header, "t,agent,x,y,theta,v,omega,ex,ey,u1,u2,tau_r,tau_l");
  int rows = 0;
  while (std::getline(f, line)) {
    ++rows;
    EXPECT_EQ(line.substr(line.find(',') + 1, 3), "a3,");
  }
  EXPECT_EQ(rows, 401);
  const CliResult j = db("export 1 --agent a1 --format json");
  ASSERT_EQ(j.code, 0);
  const json rows_json = json::parse(j.out);
  EXPECT_EQ(rows_json.size(), 401u);
  EXPECT_EQ(rows_json[0]["agent"], "a1");
  EXPECT_TRUE(rows_json[0].contains("true_x"));
}

TEST_F(DbCli, ExportMatchesTestbedSimSamplesCsv) {
  json j = json::parse(std::ifstream(kScenarios + "corner_tracking.json"));
  j["duration"] = 1.0;
  const std::string f = (dir_ / "corner.json").string(), outdir = (dir_ / "corner_out").string();
  std::ofstream(f) << j.dump();
  const std::string store = (dir_ / "corner.db").string();
  ASSERT_EQ(run("testbed-sim", f + " --out " + outdir + " --db " + store + " --quiet").code, 0);
  const CliResult e = run("testbed-db", "--db " + store + " export 1");
  std::ifstream sim_csv(outdir + "/samples.csv");
  std::stringstream ss;
  ss << sim_csv.rdbuf();
  EXPECT_EQ(e.out, ss.str());
}

TEST_F(DbCli, StatsAndCompare) {
  const json s = json::parse(db("--json stats 1").out);
  ASSERT_TRUE(s["agents"].contains("a1"));
  EXPECT_TRUE(s["agents"]["a1"]["settled"].get<bool>());
  EXPECT_GT(s["agents"]["a1"]["settling_time"].get<double>(), 0.5);
  EXPECT_LT(s["agents"]["a1"]["rms_error_after_settling"].get<double>(), 0.05);
  EXPECT_GT(s["min_distance"].get<double>(), 0.0);
  const json c = json::parse(db("--json compare 1 2").out);
  EXPECT_EQ(c["a"]["id"], 1);
  EXPECT_EQ(c["b"]["id"], 2);
  EXPECT_TRUE(c["agents"]["a3"]["b"].is_null());  // experiment 2 has two agents
  EXPECT_EQ(db("stats 1").code, 0);
  EXPECT_EQ(db("compare 1 2").code, 0);
}

TEST_F(DbCli, NotesAndTagsAreEditableOnAFinishedExperiment) {
  ASSERT_EQ(db("note 2 'a windy day'").code, 0);
  ASSERT_EQ(db("tag 2 baseline").code, 0);
  ASSERT_EQ(db("tag 2 baseline").code, 0);  // idempotent
  const json j = json::parse(db("--json show 2").out);
  EXPECT_EQ(j["notes"], "a windy day");
  EXPECT_EQ(j["tags"], json::array({"baseline"}));
}

TEST_F(DbCli, MissingIdsExitOne) {
  for (const char* cmd : {"show 99", "export 99", "stats 99", "compare 1 99", "note 99 x", "tag 99 x"}) {
    const CliResult r = db(cmd);
    EXPECT_EQ(r.code, 1) << cmd;
    EXPECT_NE(r.err.find("no experiment 99"), std::string::npos) << cmd << ": " << r.err;
  }
  const CliResult agent = db("export 1 --agent zz");
  EXPECT_EQ(agent.code, 1);
  EXPECT_NE(agent.err.find("no agent 'zz'"), std::string::npos) << agent.err;
  const CliResult nostore = run("testbed-db", "--db " + (dir_ / "nope.db").string() + " list");
  EXPECT_EQ(nostore.code, 1);
  EXPECT_FALSE(fs::exists(dir_ / "nope.db"));  // a query never creates a store
}

TEST_F(DbCli, BadUsageExitsTwo) {
  for (const char* args : {"", "frobnicate", "show", "show x", "show 0", "show 1 2", "export 1 --format xml",
                           "list --limit -3", "--bogus list", "compare 1"}) {
    const CliResult r = db(args);
    EXPECT_EQ(r.code, 2) << "'" << args << "': " << r.err;
    EXPECT_EQ(r.err.rfind("testbed-db: error: ", 0), 0u) << args << ": " << r.err;
    EXPECT_NE(r.err.find("\nRun with --help for more information.\n"), std::string::npos) << args;
  }
  EXPECT_EQ(db("--help").code, 0);
}

// Issue 12.15c: a run name with a NUL and an escape sequence, notes with a newline and a
// byte that is not UTF-8 (a store edited by hand). The text output shows them escaped, in
// full and in the column's width; --json stays valid JSON and keeps the name exact.
TEST_F(DbCli, ControlCharactersInNamesAreShownEscapedAndJsonStaysValid) {
  const std::string path = (dir_ / "names.db").string();
  const std::string name("run\0hidden\x1b[31mred", 18);
  {
    testbed::db::Store store = testbed::db::Store::open(path);
    testbed::db::ExperimentRecord e;
    e.name = name;
    e.kind = "offline";
    e.notes = std::string("line one\nline two \xff\x9b" "2J");
    e.tags = {"tag\x07"};
    store.create_experiment(e);
  }
  const CliResult list = run("testbed-db", "--db " + path + " list");
  ASSERT_EQ(list.code, 0) << list.err;
  EXPECT_NE(list.out.find("    1  run\\0hidden\\x1b[31mred   offline  created "), std::string::npos)
      << list.out;
  for (char c : list.out) EXPECT_TRUE(c == '\n' || (c >= 0x20 && c < 0x7f)) << int(c);

  const CliResult show = run("testbed-db", "--db " + path + " show 1");
  ASSERT_EQ(show.code, 0) << show.err;
  EXPECT_NE(show.out.find("experiment 1: run\\0hidden\\x1b[31mred (offline, created)"),
            std::string::npos)
      << show.out;
  EXPECT_NE(show.out.find("  tags: tag\\x07\n"), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("  notes: line one\\nline two \\xff\\x9b2J\n"), std::string::npos)
      << show.out;
  for (char c : show.out) EXPECT_TRUE(c == '\n' || (c >= 0x20 && c < 0x7f)) << int(c);

  const CliResult j = run("testbed-db", "--db " + path + " --json list");
  ASSERT_EQ(j.code, 0) << j.err;
  const json parsed = json::parse(j.out);  // throws on invalid JSON
  EXPECT_EQ(parsed[0]["name"], name);
  const CliResult js = run("testbed-db", "--db " + path + " --json show 1");
  ASSERT_EQ(js.code, 0) << js.err;
  const json shown = json::parse(js.out);
  EXPECT_EQ(shown["name"], name);
  EXPECT_EQ(shown["scenario"], "");  // not JSON: given as the text it is
  EXPECT_EQ(shown["notes"], "line one\nline two \xef\xbf\xbd\xef\xbf\xbd" "2J");  // U+FFFD
}

// A long name is cut to its column without cutting an escape in two.
TEST_F(DbCli, LongNamesAreCutToTheirColumn) {
  const std::string path = (dir_ / "long.db").string();
  {
    testbed::db::Store store = testbed::db::Store::open(path);
    testbed::db::ExperimentRecord e;
    e.name = "a-rather-long-run-name\x1b" "xyz";  // the escape would straddle column 24
    e.kind = "offline";
    store.create_experiment(e);
  }
  const CliResult list = run("testbed-db", "--db " + path + " list");
  ASSERT_EQ(list.code, 0) << list.err;
  EXPECT_NE(list.out.find("    1  a-rather-long-run-name   offline"), std::string::npos) << list.out;
}

}  // namespace
