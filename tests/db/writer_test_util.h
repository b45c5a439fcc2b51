// What the writer's tests share (tests/db/writer_test.cpp, tests/db/writer_faults_test.cpp):
// a folder of each test's own holding its store file, and the smallest records the writer
// takes.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <string>

#include "db/store.h"

namespace testbed::db::test {

// dir_: a fresh folder per test (removed after it); path_: the store file in it.
class WriterFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string("writer_") + info->test_suite_name() + "_" +
                       std::to_string(::getpid()) + "_" + info->name();
    std::replace(name.begin(), name.end(), '/', '_');  // parameterized: "Files/Suite", "Test/0"
    dir_ = std::filesystem::temp_directory_path() / name;
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / "t.db").string();
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::filesystem::path dir_;
  std::string path_;
};

// A running experiment with an empty scenario.
inline ExperimentRecord running_experiment(std::int64_t id) {
  ExperimentRecord e;
  e.id = id;
  e.name = "w";
  e.status = "running";
  e.scenario = "{}";
  return e;
}

// Agent a1's sample i: t = i / 100 s, seq i, ex = i mm, the true pose (0.5, 0.5, 0.5).
inline SampleRecord small_sample(std::int64_t experiment, int i) {
  SampleRecord s;
  s.experiment = experiment;
  s.agent = "a1";
  s.t = i * 0.01;
  s.seq = i;
  s.ex = 1e-3 * i;
  s.true_x = s.true_y = s.true_theta = 0.5;
  return s;
}

}  // namespace testbed::db::test
