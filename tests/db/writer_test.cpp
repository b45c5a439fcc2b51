// Tests of db/writer.*: the one writer thread, its batches, and drops that are counted.
#include "db/writer.h"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "tests/db/writer_test_util.h"

namespace testbed::db {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

class WriterTest : public test::WriterFixture {
 protected:
  static ExperimentRecord experiment(std::int64_t id) { return test::running_experiment(id); }
  static SampleRecord sample(std::int64_t exp, int i) { return test::small_sample(exp, i); }
};

TEST_F(WriterTest, EverythingPushedIsCommittedInOrder) {
  {
    Writer w(path_);
    w.push(experiment(1));
    for (int i = 0; i < 10000; ++i) w.push(sample(1, i));
    w.push(StatusUpdate{1, "finished", 0, 123.0, "duration"});
    w.flush();
    EXPECT_EQ(w.dropped(), 0u);
    EXPECT_EQ(w.errors(), 0u) << w.last_error();
  }
  Store s = Store::open(path_, Store::Mode::kReadOnly);
  EXPECT_EQ(s.count_samples(1), 10000);
  EXPECT_EQ(s.experiment(1)->status, "finished");
  SampleCursor c = s.samples(1);
  SampleRecord r;
  int i = 0;
  while (c.next(r)) EXPECT_EQ(r.seq, i++);
}

TEST_F(WriterTest, CommitsOnItsOwnWithoutFlush) {
  Writer w(path_, {.max_queued = 1000, .flush_every = 20ms});
  w.push(experiment(1));
  w.push(sample(1, 0));
  Store reader = Store::open(path_, Store::Mode::kReadOnly);
  // Hang guard only: the periodic flush makes the row visible to another connection.
  const auto end = std::chrono::steady_clock::now() + 10s;
  while (reader.count_samples(1) == 0 && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(1ms);
  EXPECT_EQ(reader.count_samples(1), 1);
}

TEST_F(WriterTest, AFullQueueDropsSamplesAndRecordsHowMany) {
  // A writer that writes only when asked, so the queue fills deterministically.
  Writer w(path_, {.max_queued = 100, .flush_every = std::chrono::hours(1)});
  w.push(experiment(1));
  for (int i = 0; i < 1000; ++i) w.push(sample(1, i));
  EventRecord ev;
  ev.experiment = 1;
  ev.kind = "never_dropped";
  w.push(ev);  // not a sample: never dropped, even now
  EXPECT_EQ(w.dropped(), 900u);
  w.flush();
  Store s = Store::open(path_, Store::Mode::kReadOnly);
  EXPECT_EQ(s.count_samples(1), 100);
  bool dropped_event = false, kept = false;
  for (const EventRecord& e : s.events(1)) {
    if (e.kind == "dropped") {
      dropped_event = true;
      EXPECT_NE(e.detail.find("\"samples\": 900"), std::string::npos) << e.detail;
    }
    kept |= e.kind == "never_dropped";
  }
  EXPECT_TRUE(dropped_event);
  EXPECT_TRUE(kept);
}

TEST_F(WriterTest, ARefusedRecordDoesNotCostTheBatch) {
  Writer w(path_);
  w.push(experiment(1));
  w.push(sample(99, 0));  // no experiment 99: refused by the foreign key
  w.push(sample(1, 1));
  w.flush();
  EXPECT_EQ(w.errors(), 1u);
  EXPECT_FALSE(w.last_error().empty());
  Store s = Store::open(path_, Store::Mode::kReadOnly);
  EXPECT_EQ(s.count_samples(1), 1);
}

TEST_F(WriterTest, AnnotationsReportTheirOutcome) {
  Writer w(path_);
  w.push(experiment(1));
  std::atomic<int> ok{-1}, missing{-1};
  std::atomic<WriteOutcome::Result> missing_result{WriteOutcome::Result::kOk};
  w.push(AnnotationUpdate{1, std::string("a note"), std::vector<std::string>{"x", "y"},
                          [&](const WriteOutcome& o) { ok = o.ok(); }});
  w.push(AnnotationUpdate{42, std::string("nope"), std::nullopt, [&](const WriteOutcome& o) {
                            missing_result = o.result;
                            missing = o.ok();
                          }});
  w.flush();
  EXPECT_EQ(ok, 1);
  EXPECT_EQ(missing, 0);
  EXPECT_EQ(missing_result, WriteOutcome::Result::kNotFound);
  Store s = Store::open(path_, Store::Mode::kReadOnly);
  EXPECT_EQ(s.experiment(1)->notes, "a note");
  EXPECT_EQ(s.experiment(1)->tags, (std::vector<std::string>{"x", "y"}));
}

}  // namespace
}  // namespace testbed::db
