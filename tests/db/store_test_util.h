// Records with every field set, comparisons field by field, and temporary store files,
// for the db tests.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "db/store.h"

namespace testbed::db::test {

inline ExperimentRecord experiment_record(std::int64_t id, const std::string& status) {
  ExperimentRecord e;
  e.id = id;
  e.name = "circle pentagon " + std::to_string(id);
  e.kind = id % 2 ? "live" : "offline";
  e.status = status;
  e.scenario = R"({"name": "circle", "duration": 60})";
  e.software_version = "0.1.0";
  e.git_commit = "0123abcd";
  e.created = 1.7e9 + 0.125 * static_cast<double>(id);
  e.started = status == "created" ? 0 : e.created + 1.5;
  e.ended = status == "created" || status == "running" ? 0 : e.created + 61.75;
  e.duration = 60;
  e.time_scale = 0.5;
  e.stop_reason = e.ended > 0 ? "duration reached" : "";
  e.notes = "first try, 'quoted' notes";
  e.tags = {"circle", "pentagon"};
  return e;
}

inline AgentRecord agent_record(std::int64_t experiment, const std::string& agent) {
  return {
      experiment,
      agent,
      "daemon-" + agent,
      "sim",
      "agent1",
      R"({"m": 10, "J": 0.13, "eta": 1, "gamma": 0.5, "l": 0.15, "r": 0.05, "max_torque": null})",
      "reference",
      0.5,
      -0.8,
      "smooth",
      R"({"Ke": 2, "Kz": 10, "L": 0.2})"};
}

inline ReferenceRecord reference_record(std::int64_t experiment, std::int64_t seq) {
  const double t = 0.01 * static_cast<double>(seq);
  return {experiment,   seq,          t,   std::cos(t), std::sin(t), -std::sin(t), std::cos(t),
          -std::cos(t), -std::sin(t), 1.0, 0.1};
}

inline SampleRecord sample_record(std::int64_t experiment, const std::string& agent, double t,
                                  std::int64_t seq) {
  SampleRecord s;
  s.experiment = experiment;
  s.agent = agent;
  s.t = t;
  s.seq = seq;
  s.x = 1.0 + t, s.y = -2.0 + t, s.theta = 0.3 * t, s.v = 0.5, s.omega = -0.1;
  s.ex = 1e-3 * t, s.ey = -2e-3, s.u1 = 0.7, s.u2 = -0.2, s.tau_r = 0.31, s.tau_l = -0.29;
  s.true_x = s.x + 1e-4, s.true_y = s.y - 1e-4, s.true_theta = s.theta + 1e-5;
  s.latency = 0.004;
  s.overruns = seq % 3;
  s.mode = seq % 2 ? "running" : "holding";
  return s;
}

inline EventRecord event_record(std::int64_t experiment, double t, const std::string& kind) {
  EventRecord e;
  e.experiment = experiment;
  e.t = t;
  e.wall = 1.7e9 + t;
  e.kind = kind;
  e.detail = R"({"reason": "test"})";
  return e;
}

inline void expect_same(const ExperimentRecord& a, const ExperimentRecord& b) {
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.kind, b.kind);
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.scenario, b.scenario);
  EXPECT_EQ(a.software_version, b.software_version);
  EXPECT_EQ(a.git_commit, b.git_commit);
  EXPECT_EQ(a.created, b.created);
  EXPECT_EQ(a.started, b.started);
  EXPECT_EQ(a.ended, b.ended);
  EXPECT_EQ(a.duration, b.duration);
  EXPECT_EQ(a.time_scale, b.time_scale);
  EXPECT_EQ(a.stop_reason, b.stop_reason);
  EXPECT_EQ(a.notes, b.notes);
  EXPECT_EQ(a.tags, b.tags);
}

inline void expect_same(const AgentRecord& a, const AgentRecord& b) {
  EXPECT_EQ(a.experiment, b.experiment);
  EXPECT_EQ(a.agent, b.agent);
  EXPECT_EQ(a.daemon, b.daemon);
  EXPECT_EQ(a.plant, b.plant);
  EXPECT_EQ(a.robot, b.robot);
  EXPECT_EQ(a.params, b.params);
  EXPECT_EQ(a.leader, b.leader);
  EXPECT_EQ(a.lx_off, b.lx_off);
  EXPECT_EQ(a.ly_off, b.ly_off);
  EXPECT_EQ(a.ly_comp, b.ly_comp);
  EXPECT_EQ(a.gains, b.gains);
}

inline void expect_same(const ReferenceRecord& a, const ReferenceRecord& b) {
  EXPECT_EQ(a.experiment, b.experiment);
  EXPECT_EQ(a.seq, b.seq);
  EXPECT_EQ(a.t, b.t);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.dx, b.dx);
  EXPECT_EQ(a.dy, b.dy);
  EXPECT_EQ(a.ddx, b.ddx);
  EXPECT_EQ(a.ddy, b.ddy);
  EXPECT_EQ(a.vd, b.vd);
  EXPECT_EQ(a.omegad, b.omegad);
}

inline void expect_same(const SampleRecord& a, const SampleRecord& b) {
  EXPECT_EQ(a.experiment, b.experiment);
  EXPECT_EQ(a.agent, b.agent);
  EXPECT_EQ(a.t, b.t);
  EXPECT_EQ(a.seq, b.seq);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.theta, b.theta);
  EXPECT_EQ(a.v, b.v);
  EXPECT_EQ(a.omega, b.omega);
  EXPECT_EQ(a.ex, b.ex);
  EXPECT_EQ(a.ey, b.ey);
  EXPECT_EQ(a.u1, b.u1);
  EXPECT_EQ(a.u2, b.u2);
  EXPECT_EQ(a.tau_r, b.tau_r);
  EXPECT_EQ(a.tau_l, b.tau_l);
  EXPECT_EQ(a.true_x, b.true_x);
  EXPECT_EQ(a.true_y, b.true_y);
  EXPECT_EQ(a.true_theta, b.true_theta);
  EXPECT_EQ(a.latency, b.latency);
  EXPECT_EQ(a.overruns, b.overruns);
  EXPECT_EQ(a.mode, b.mode);
}

inline void expect_same(const EventRecord& a, const EventRecord& b) {
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.experiment, b.experiment);
  EXPECT_EQ(a.t, b.t);
  EXPECT_EQ(a.wall, b.wall);
  EXPECT_EQ(a.agent, b.agent);
  EXPECT_EQ(a.kind, b.kind);
  EXPECT_EQ(a.detail, b.detail);
}

inline std::vector<SampleRecord> read_all(const Store& s, std::int64_t experiment,
                                          const SampleFilter& f = {}) {
  std::vector<SampleRecord> out;
  SampleCursor c = s.samples(experiment, f);
  SampleRecord r;
  while (c.next(r)) out.push_back(r);
  return out;
}

// A store path in the temp directory, unique to this process and test; removed (with
// its -wal and -shm) before and after.
class TempStore {
 public:
  TempStore() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "_" + info->name();
    for (char& c : name)
      if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';  // TEST_P names have '/'
    path_ = (std::filesystem::temp_directory_path() /
             ("testbed_db_" + std::to_string(::getpid()) + "_" + name + ".db"))
                .string();
    remove();
  }
  ~TempStore() { remove(); }
  TempStore(const TempStore&) = delete;
  TempStore& operator=(const TempStore&) = delete;
  const std::string& path() const { return path_; }

 private:
  void remove() const {
    std::error_code ec;
    for (const char* suffix : {"", "-wal", "-shm", "-journal"})
      std::filesystem::remove(path_ + suffix, ec);
  }
  std::string path_;
};

}  // namespace testbed::db::test
