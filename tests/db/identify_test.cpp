// db/identify: m, η, J, γ of agent1 and agent2 (paper Table I) back from simulated runs
// (testbed-sim --db) within 5 %, with seeded encoder-like noise on the logged v and ω; runs
// with too little excitation say so and give no estimates; testbed-db identify as a user
// runs it (exit codes, --json, --out).
#include "db/identify.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>

#include "db/store.h"

namespace testbed::db {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kBin = std::string(TESTBED_BINARY_DIR) + "/bin/";
const std::string kScenarios = std::string(TESTBED_SOURCE_DIR) + "/scenarios/";

// Paper Table I.
struct Truth {
  double m, eta, J, gamma;
};
const std::map<std::string, Truth> kTableI = {{"agent1", {27, 18.0, 1.42, 9.47}},
                                              {"agent2", {25, 13.37, 1.03, 5.51}}};

// Speeds differenced from 2048-tick encoders over a 10 ms sample: quantisation of
// 2π·0.1 m / 2048 = 0.31 mm per wheel gives about 0.01 m/s on v and 0.04 rad/s on ω.
constexpr double kNoiseV = 0.01, kNoiseOmega = 0.04;

struct CliResult {
  int code;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// A slalom of timed waypoints: the lateral side alternates every 2 s while the forward
// step changes (1, 2, 3 m), so speed and turn rate never settle. Table I robots;
// control and log rates as given.
json slalom(const std::string& name, int control_rate, int log_rate) {
  json points = json::array({{0, 0, 0}});
  double x = 0;
  for (int k = 1; k <= 30; ++k) {
    x += std::array{2.0, 1.0, 3.0}[k % 3];
    points.push_back({2.0 * k, x, k % 2 ? 1.5 : -1.5});
  }
  return {{"name", name},
          {"duration", 60.0},
          {"control_rate", control_rate},
          {"log_rate", log_rate},
          {"reference", {{"type", "waypoints"}, {"points", points}}},
          {"agents",
           {{{"id", "a1"}, {"robot", "agent1"}, {"leader", "reference"}, {"start", {0, -0.2, 30}}},
            {{"id", "a2"},
             {"robot", "agent2"},
             {"leader", "reference"},
             {"start", {-0.3, 0.2, 20}},
             {"offset", {0.3, 0.0}}}}}};
}

// The shipped lemniscate wedge (control at 1 kHz, logged at 100 Hz), shortened: after
// the start the paths curve slowly, so J is excited mostly by the start transient.
json lemniscate_wedge() {
  json j = json::parse(std::ifstream(kScenarios + "lemniscate_wedge.json"));
  j["duration"] = 60.0;
  return j;
}

// Steady motion: a straight line and a circle at constant speed (and turn rate).
json line() {
  return {{"name", "line"},
          {"duration", 40.0},
          {"reference", {{"type", "line"}, {"speed", 0.5}, {"start", {0, 0, 0}}}},
          {"agents",
           {{{"id", "a1"}, {"robot", "agent1"}, {"leader", "reference"}, {"start", {-0.3, 0.1, 0}}},
            {{"id", "a2"},
             {"robot", "agent2"},
             {"leader", "reference"},
             {"start", {-0.5, -0.4, 0}},
             {"offset", {0.5, -0.4}}}}}};
}

json circle() {
  json j = json::parse(std::ifstream(kScenarios + "circle_pentagon.json"));
  j["duration"] = 60.0;
  return j;
}

class Identify : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("testbed_identify_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    clean_ = (dir_ / "clean.db").string();
    noisy_ = (dir_ / "noisy.db").string();
    ids_.clear();
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  // The experiment id of scenario `name`, run on first use (ctest runs each test in a
  // process of its own: it simulates only what it needs) into clean_ (as testbed-sim
  // logged it) and noisy_ (the same with noise, seeded per scenario).
  static std::int64_t experiment(const std::string& name) {
    if (const auto it = ids_.find(name); it != ids_.end()) return it->second;
    static const std::map<std::string, std::pair<json (*)(), unsigned>> kScenario = {
        {"slalom", {[] { return slalom("slalom", 100, 100); }, 1001}},
        {"slalom-1khz", {[] { return slalom("slalom-1khz", 1000, 100); }, 1002}},
        {"lemniscate-wedge", {lemniscate_wedge, 1003}},
        {"line", {line, 1004}},
        {"circle-pentagon", {circle, 1005}}};
    const auto& [make, seed] = kScenario.at(name);
    const std::string f = (dir_ / (name + ".json")).string();
    std::ofstream(f) << make().dump();
    EXPECT_EQ(run("testbed-sim", f + " --db " + clean_ + " --quiet").code, 0) << f;
    const Store src = Store::open(clean_, Store::Mode::kReadOnly);
    const std::int64_t id = src.max_experiment_id();
    Store dst = Store::open(noisy_);
    copy_with_noise(src, dst, id, seed);
    return ids_[name] = id;
  }

  // Experiment `id` of src into dst (same id), with N(0, σ²) added to every v and ω.
  static void copy_with_noise(const Store& src, Store& dst, std::int64_t id, unsigned seed) {
    ExperimentRecord e = *src.experiment(id);
    const std::string status = e.status;
    e.status = "running";
    dst.begin();
    dst.insert_experiment(e);
    for (const AgentRecord& a : src.agents(id)) dst.insert_agent(a);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> normal(0.0, 1.0);
    SampleCursor c = src.samples(id);
    SampleRecord s;
    while (c.next(s)) {
      s.v += kNoiseV * normal(rng);
      s.omega += kNoiseOmega * normal(rng);
      dst.insert_sample(s);
    }
    dst.update_status(id, status, 0, e.ended, e.stop_reason);
    dst.commit();
  }

  static CliResult run(const std::string& tool, const std::string& args) {
    const fs::path out = dir_ / "out.txt", err = dir_ / "err.txt";
    const int st = std::system(
        (kBin + tool + " " + args + " >" + out.string() + " 2>" + err.string()).c_str());
    return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, slurp(out), slurp(err)};
  }
  static CliResult db(const std::string& args) {
    return run("testbed-db", "--db " + noisy_ + " " + args);
  }

  static Identification identify_in(const std::string& path, const std::string& scenario,
                                    const std::string& agent, IdentifyOptions o = {}) {
    const std::int64_t id = experiment(scenario);
    const Store s = Store::open(path, Store::Mode::kReadOnly);
    for (const AgentRecord& a : s.agents(id))
      if (a.agent == agent) return identify_agent(s, *s.experiment(id), a, o);
    ADD_FAILURE() << "no agent " << agent;
    return {};
  }

  // Every estimate within `tolerance` of Table I; prints the errors and interval widths
  // (the figures in docs/database.md).
  static void expect_table_i(const Identification& id, const std::string& robot,
                             const std::string& what, double tolerance = 0.05) {
    ASSERT_TRUE(id.ok()) << what << ": " << id.message();
    const Truth t = kTableI.at(robot);
    const std::pair<const ParameterEstimate*, double> checks[] = {{&id.linear.inertia, t.m},
                                                                  {&id.linear.friction, t.eta},
                                                                  {&id.angular.inertia, t.J},
                                                                  {&id.angular.friction, t.gamma}};
    std::printf("[ identify ] %-34s", what.c_str());
    for (const auto& [p, truth] : checks) {
      const double err = p->value / truth - 1;
      std::printf("  %s %+6.2f %% (CI ±%.1f %%)", p->name.c_str(), 100 * err,
                  100 * p->relative_ci());
      EXPECT_LT(std::abs(err), tolerance)
          << what << ": " << p->name << " = " << p->value << ", Table I " << truth;
      ASSERT_TRUE(p->stored.has_value());
      EXPECT_EQ(*p->stored, truth);  // the store holds the simulated robot's parameters
    }
    std::printf("\n");
    EXPECT_GT(id.linear.r2, 0.0);
    EXPECT_GT(id.angular.r2, 0.0);
  }

  static fs::path dir_;
  static std::string clean_, noisy_;
  static std::map<std::string, std::int64_t> ids_;
};
fs::path Identify::dir_;
std::string Identify::clean_, Identify::noisy_;
std::map<std::string, std::int64_t> Identify::ids_;

TEST_F(Identify, SlalomAt100HzHeldInputs) {
  for (const auto& [agent, robot] : {std::pair{"a1", "agent1"}, std::pair{"a2", "agent2"}}) {
    const Identification exact = identify_in(clean_, "slalom", agent);
    EXPECT_EQ(exact.hold, InputHold::kZeroOrderHold);
    EXPECT_EQ(exact.input, "torques");
    expect_table_i(exact, robot, std::string("slalom 100 Hz, exact v, ω, ") + agent, 0.001);
    expect_table_i(identify_in(noisy_, "slalom", agent), robot,
                   std::string("slalom 100 Hz, noisy, ") + agent);
    IdentifyOptions half;  // the second half is enough
    half.from = 30;
    expect_table_i(identify_in(noisy_, "slalom", agent, half), robot,
                   std::string("slalom t >= 30 s, noisy, ") + agent);
  }
}

TEST_F(Identify, SlalomLoggedSlowerThanControlled) {
  for (const auto& [agent, robot] : {std::pair{"a1", "agent1"}, std::pair{"a2", "agent2"}}) {
    const Identification exact = identify_in(clean_, "slalom-1khz", agent);
    EXPECT_EQ(exact.hold, InputHold::kInterpolated);
    expect_table_i(exact, robot, std::string("slalom 1 kHz/100 Hz, exact, ") + agent, 0.001);
    expect_table_i(identify_in(noisy_, "slalom-1khz", agent), robot,
                   std::string("slalom 1 kHz/100 Hz, noisy, ") + agent);
  }
}

// Followers of robot leaders too; a4's input jolts faster than 100 Hz at the start, and
// those windows are left out rather than fitted wrong.
TEST_F(Identify, LemniscateWedge) {
  for (const auto& [agent, robot] : {std::pair{"a1", "agent1"}, std::pair{"a2", "agent2"},
                                     std::pair{"a3", "agent1"}, std::pair{"a4", "agent2"}})
    expect_table_i(identify_in(clean_, "lemniscate-wedge", agent), robot,
                   std::string("lemniscate wedge, exact, ") + agent, 0.005);
  EXPECT_GT(identify_in(clean_, "lemniscate-wedge", "a4").linear.unresolved, 0);
  // With noise, m, η, γ still come back within 5 %; J, excited only at the start, within
  // the interval it reports.
  for (const auto& [agent, robot] : {std::pair{"a1", "agent1"}, std::pair{"a2", "agent2"}}) {
    const Identification id = identify_in(noisy_, "lemniscate-wedge", agent);
    ASSERT_TRUE(id.ok()) << id.message();
    const Truth t = kTableI.at(robot);
    EXPECT_NEAR(id.linear.inertia.value, t.m, 0.05 * t.m);
    EXPECT_NEAR(id.linear.friction.value, t.eta, 0.05 * t.eta);
    EXPECT_NEAR(id.angular.friction.value, t.gamma, 0.05 * t.gamma);
    EXPECT_GT(t.J, id.angular.inertia.ci_low);
    EXPECT_LT(t.J, id.angular.inertia.ci_high);
    std::printf(
        "[ identify ] lemniscate wedge, noisy, %s: m %+.2f %%, eta %+.2f %%, J %+.2f %% (CI ±%.1f "
        "%%), gamma %+.2f %%\n",
        agent, 100 * (id.linear.inertia.value / t.m - 1),
        100 * (id.linear.friction.value / t.eta - 1), 100 * (id.angular.inertia.value / t.J - 1),
        100 * id.angular.inertia.relative_ci(), 100 * (id.angular.friction.value / t.gamma - 1));
  }
}

TEST_F(Identify, StraightLineAfterConvergenceIsTooLittleExcitation) {
  IdentifyOptions o;
  o.from = 20;  // the start transient is over
  for (const std::string& path : {noisy_, clean_}) {
    const Identification id = identify_in(path, "line", "a1", o);
    EXPECT_FALSE(id.ok());
    EXPECT_FALSE(id.linear.identified);
    EXPECT_FALSE(id.angular.identified);
    const std::string m = id.message();
    EXPECT_NE(m.find("too little excitation to identify m and η"), std::string::npos) << m;
    EXPECT_NE(m.find("nor to identify J and γ"), std::string::npos) << m;
    EXPECT_NE(m.find("u2 is"), std::string::npos) << m;  // names the missing input
    EXPECT_EQ(to_json(id)["parameters"]["J"]["estimate"], nullptr);
    std::printf("[ identify ] line t >= 20 s (%s): %s\n", path == noisy_ ? "noisy" : "exact",
                m.c_str());
  }
  // With its start transient the linear equation is excited, the angular one is not.
  const Identification whole = identify_in(noisy_, "line", "a1");
  EXPECT_FALSE(whole.ok());
  EXPECT_FALSE(whole.angular.identified);
}

TEST_F(Identify, CircleAfterConvergenceIsTooLittleExcitation) {
  IdentifyOptions o;
  o.from = 30;
  for (const std::string& path : {noisy_, clean_})
    for (const char* agent : {"a1", "a2"}) {
      const Identification id = identify_in(path, "circle-pentagon", agent, o);
      EXPECT_FALSE(id.linear.identified) << agent;
      EXPECT_FALSE(id.angular.identified) << agent;
      EXPECT_NE(id.message().find("too little excitation"), std::string::npos);
    }
}

TEST_F(Identify, TooFewSamples) {
  IdentifyOptions o;
  o.from = 10, o.to = 12;  // 201 samples: 9 windows of 0.2 s
  const Identification id = identify_in(noisy_, "slalom", "a1", o);
  EXPECT_FALSE(id.ok());
  EXPECT_NE(id.message().find("only 9 windows of 0.2 s"), std::string::npos) << id.message();
}

TEST(IdentifyPure, RobotFileKeepsTheStoredFields) {
  Identification id;
  id.linear.inertia.value = 20, id.linear.friction.value = 10;
  id.angular.inertia.value = 1, id.angular.friction.value = 5;
  const json a = identified_robot(id, R"({"m": 1, "J": 1, "eta": 1, "gamma": 1, "l": 0.2, "r": 0.05,
                                          "max_torque": 2.5})");
  EXPECT_EQ(a, json::parse(R"({"m": 20, "J": 1, "eta": 10, "gamma": 5, "l": 0.2, "r": 0.05,
                               "max_torque": 2.5})"));
  const json b = identified_robot(id, R"({"m": 1, "J": 1, "eta": 1, "gamma": 1, "l": 0.2, "r": 0.05,
                                          "max_torque": null})");
  EXPECT_FALSE(b.contains("max_torque"));  // load_robot_file wants a number or no key
}

// --- testbed-db identify ---

TEST_F(Identify, CliPrintsTheTableAndWritesARobotFile) {
  const std::string id = std::to_string(experiment("slalom"));
  const std::string robot = (dir_ / "a2.json").string();
  const CliResult r = db("identify " + id + " --agent a2 --out " + robot);
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* s : {"agent a2", "m [kg]", "eta [kg/s]", "J [kg m²]", "gamma [kg m²/s]",
                        "95 % CI", "linear", "angular", "residual RMS"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
  std::printf("%s", r.out.c_str());

  // The file has every field load_robot_file reads: the simulator runs it as a robot.
  const json file = json::parse(slurp(robot));
  EXPECT_EQ(file.size(), 6u) << file.dump();  // m, J, eta, gamma, l, r (max_torque was null)
  EXPECT_EQ(file["l"], 0.203);
  EXPECT_EQ(file["r"], 0.10);
  EXPECT_NEAR(file["J"].get<double>(), 1.03, 0.05 * 1.03);
  json sc = line();
  sc["duration"] = 1.0;
  sc["robots"] = {{"identified", file}};
  sc["agents"][0]["robot"] = "identified";
  const std::string f = (dir_ / "uses_identified.json").string();
  std::ofstream(f) << sc.dump();
  EXPECT_EQ(
      run("testbed-sim", f + " --out " + (dir_ / "uses_identified").string() + " --quiet").code, 0);
}

TEST_F(Identify, CliJsonShape) {
  const std::string id = std::to_string(experiment("slalom"));
  const CliResult r = db("--json identify " + id + " --agent a1 --from 5 --to 40");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["identified"], true);
  EXPECT_EQ(j["experiment"], experiment("slalom"));
  EXPECT_EQ(j["agent"], "a1");
  EXPECT_EQ(j["message"], "");
  EXPECT_EQ(j["hold"], "zoh");
  EXPECT_EQ(j["input"], "torques");
  EXPECT_DOUBLE_EQ(j["from"].get<double>(), 5.0);
  for (const char* p : {"m", "eta", "J", "gamma"}) {
    const json& e = j["parameters"][p];
    ASSERT_TRUE(e["estimate"].is_number()) << p;
    ASSERT_EQ(e["ci95"].size(), 2u);
    EXPECT_LT(e["ci95"][0].get<double>(), e["estimate"].get<double>());
    EXPECT_GT(e["ci95"][1].get<double>(), e["estimate"].get<double>());
    EXPECT_LT(std::abs(e["relative_error"].get<double>()), 0.05) << p;
    EXPECT_TRUE(e["stored"].is_number());
  }
  for (const char* eq : {"linear", "angular"}) {
    const json& e = j["equations"][eq];
    EXPECT_EQ(e["identified"], true);
    EXPECT_GT(e["windows"].get<int>(), 100);
    EXPECT_TRUE(e["residual_rms"].is_number());
    EXPECT_TRUE(e["r2"].is_number());
    EXPECT_TRUE(e["condition"].is_number());
    EXPECT_TRUE(e["problems"].empty());
  }
}

TEST_F(Identify, CliTooLittleExcitationExitsThreeWithoutNumbers) {
  const std::string id = std::to_string(experiment("line"));
  const std::string robot = (dir_ / "never.json").string();
  const CliResult r = db("identify " + id + " --agent a2 --from 20 --out " + robot);
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.err.find("identify J and γ: u2 is"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not written"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("(not identified)"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("[kg m²]            1."), std::string::npos);
  EXPECT_FALSE(fs::exists(robot));
  const CliResult j = db("--json identify " + id + " --agent a2 --from 20");
  EXPECT_EQ(j.code, 3);
  const json out = json::parse(j.out);
  EXPECT_EQ(out["identified"], false);
  EXPECT_EQ(out["parameters"]["gamma"]["estimate"], nullptr);
  EXPECT_EQ(out["parameters"]["gamma"]["ci95"], nullptr);
  EXPECT_FALSE(out["equations"]["angular"]["problems"].empty());
  EXPECT_NE(out["message"].get<std::string>().find("too little excitation"), std::string::npos);
}

TEST_F(Identify, CliNotFoundAndBadUsage) {
  const std::string id = std::to_string(experiment("line"));
  const CliResult none = db("identify 99 --agent a1");
  EXPECT_EQ(none.code, 1);
  EXPECT_NE(none.err.find("no experiment 99"), std::string::npos) << none.err;
  const CliResult agent = db("identify " + id + " --agent zz");
  EXPECT_EQ(agent.code, 1);
  EXPECT_NE(agent.err.find("no agent 'zz'"), std::string::npos) << agent.err;
  for (const char* args :
       {"identify", "identify 1", "identify x --agent a1", "identify 1 2 --agent a1",
        "identify 1 --agent a1 --from x", "identify 1 --agent a1 --from 5 --to 2",
        "identify 1 --agent a1 --window 0", "identify 1 --agent a1 --to"}) {
    const CliResult r = db(args);
    EXPECT_EQ(r.code, 2) << "'" << args << "': " << r.err;
    EXPECT_EQ(r.err.rfind("testbed-db: error: ", 0), 0u) << args << ": " << r.err;
    EXPECT_NE(r.err.find("\nRun with --help for more information.\n"), std::string::npos) << args;
  }
}

}  // namespace
}  // namespace testbed::db
