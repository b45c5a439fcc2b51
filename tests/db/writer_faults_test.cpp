// The store's faults (issue 12, items 10 to 13; docs/database.md, "Faults"): a full store,
// a store file deleted while the writer has it open, a reader that stops half-way, and
// drops that must be recorded (live) or never happen (offline).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "db/export.h"
#include "db/sqlite_util.h"
#include "db/writer.h"
#include "tests/db/writer_test_util.h"

namespace testbed::db {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using nlohmann::json;

constexpr auto kHangGuard = 10s;  // only there so that a broken writer cannot hang ctest

class WriterFaults : public test::WriterFixture {
 protected:
  static ExperimentRecord experiment(std::int64_t id) { return test::running_experiment(id); }
  static SampleRecord sample(std::int64_t exp, int i) { return test::small_sample(exp, i); }
  // The "samples" of every `dropped` event of an experiment, summed.
  static std::uint64_t recorded_drops(const Store& s, std::int64_t exp, const std::string& reason = "") {
    std::uint64_t n = 0;
    for (const EventRecord& e : s.events(exp)) {
      if (e.kind != "dropped") continue;
      const json d = json::parse(e.detail);
      if (reason.empty() || d["reason"] == reason) n += d["samples"].get<std::uint64_t>();
    }
    return n;
  }
  static std::string integrity(const Store& s) {
    Stmt st(s.handle(), "PRAGMA integrity_check", "integrity");
    return st.step() ? st.text(0) : "";
  }
  std::uintmax_t wal_size() const {
    std::error_code ec;
    const auto n = fs::file_size(path_ + "-wal", ec);
    return ec ? 0 : n;
  }
};

// ---------------------------------------------------------------- 13: drops

// Live: the samples dropped before an experiment's end are recorded with it. They were
// recorded after the end in the same batch, which the frozen record refused.
TEST_F(WriterFaults, DropsJustBeforeTheEndAreRecordedAndAddUpToWhatWasDropped) {
  {
    Writer w(path_, {.max_queued = 100, .flush_every = std::chrono::hours(1)});
    w.push(experiment(1));
    for (int i = 0; i < 1000; ++i) w.push(sample(1, i));
    w.push(StatusUpdate{1, "finished", 0, 123.0, "duration"});
    w.flush();
    EXPECT_EQ(w.dropped(), 900u);
    EXPECT_EQ(w.errors(), 0u) << w.last_error();
  }
  Store s = Store::open(path_, Store::Mode::kReadOnly);
  EXPECT_EQ(s.experiment(1)->status, "finished");
  EXPECT_EQ(s.count_samples(1), 100);
  EXPECT_EQ(recorded_drops(s, 1), 900u);
}

// Offline: a producer far faster than the writer waits for it, and nothing is dropped.
TEST_F(WriterFaults, WaitWhenFullDropsNothing) {
  {
    Writer w(path_, {.max_queued = 100, .flush_every = std::chrono::hours(1), .wait_when_full = true});
    w.push(experiment(1));
    for (int i = 0; i < 20000; ++i) w.push(sample(1, i));
    w.flush();
    EXPECT_EQ(w.dropped(), 0u);
  }
  Store s = Store::open(path_, Store::Mode::kReadOnly);
  EXPECT_EQ(s.count_samples(1), 20000);
  EXPECT_EQ(recorded_drops(s, 1), 0u);
}

// testbed-sim --db of a run far bigger than the writer's queue (1.2 million samples and
// references, produced faster than they are written) records every one and exits 0.
TEST_F(WriterFaults, OfflineSimulatorRecordsEverySampleOfABigRun) {
  json sc = json::parse(std::ifstream(std::string(TESTBED_SOURCE_DIR) + "/scenarios/circle_pentagon.json"));
  sc["duration"] = 2400.0;
  sc["control_rate"] = 100;
  sc["log_rate"] = 100;
  const std::string file = (dir_ / "big.json").string();
  std::ofstream(file) << sc.dump();
  const std::string cmd = std::string(TESTBED_BINARY_DIR) + "/bin/testbed-sim " + file + " --db " + path_ +
                          " --quiet 2>" + (dir_ / "err.txt").string();
  const int st = std::system(cmd.c_str());
  std::ifstream err(dir_ / "err.txt");
  const std::string err_text((std::istreambuf_iterator<char>(err)), {});
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 0) << err_text;
  Store s = Store::open(path_, Store::Mode::kReadOnly);
  const std::int64_t agents = static_cast<std::int64_t>(sc["agents"].size());
  EXPECT_EQ(s.count_samples(1), agents * 240001);  // t = 0 to 2400 s at 100 Hz, both ends
  EXPECT_EQ(recorded_drops(s, 1), 0u);
  EXPECT_EQ(s.experiment(1)->status, "finished");
}

// ---------------------------------------------------------------- 10: a full store

// The store fills (max_page_count, as a small disk would): the failure is visible at once,
// an annotation is answered as not saved, samples are counted lost, the rest (the stop,
// its events) is kept; when space returns, the record is complete and consistent.
TEST_F(WriterFaults, AFullStoreFailsVisiblyKeepsTheRecordAndCompletesItWhenSpaceReturns) {
  // Batches only when asked (flush, or 16 384 records queued): each flush() is one batch.
  Writer w(path_, {.flush_every = std::chrono::hours(1)});
  w.push(experiment(1));
  for (int i = 0; i < 100; ++i) w.push(sample(1, i));
  w.flush();
  ASSERT_TRUE(w.health().ok);
  std::int64_t pages = 0;
  {
    Store r = Store::open(path_, Store::Mode::kReadOnly);
    Stmt st(r.handle(), "PRAGMA page_count", "page count");
    ASSERT_TRUE(st.step());
    pages = st.int64(0);
  }
  w.set_max_page_count(static_cast<int>(pages) + 2);  // room for a few dozen samples, no more
  int pushed = 100;
  for (; pushed < 20000; ++pushed) w.push(sample(1, pushed));
  w.flush();
  const StoreHealth h = w.health();
  EXPECT_FALSE(h.ok);
  EXPECT_TRUE(h.disk_full);
  EXPECT_NE(h.error.find("full"), std::string::npos) << h.error;
  EXPECT_GT(h.lost, 0u);
  EXPECT_GT(h.failed_since, 0);

  // A change asked for now, in a batch the store cannot write, is answered as not saved.
  std::atomic<int> result{-1};
  w.push(AnnotationUpdate{1, std::string("a note"), std::nullopt,
                          [&](const WriteOutcome& o) { result = static_cast<int>(o.result); }});
  for (const int end = pushed + 1000; pushed < end; ++pushed) w.push(sample(1, pushed));
  // What the server records when it stops the experiment for the failure.
  EventRecord ev;
  ev.experiment = 1;
  ev.t = 199.0;
  ev.kind = "store_failed";
  w.push(ev);
  w.push(StatusUpdate{1, "stopped", 0, 456.0, "store failed"});
  w.flush();
  EXPECT_EQ(result, static_cast<int>(WriteOutcome::Result::kDiskFull));
  EXPECT_FALSE(w.health().ok);
  {
    Store r = Store::open(path_, Store::Mode::kReadOnly);  // consistent meanwhile: whole batches
    EXPECT_EQ(r.experiment(1)->status, "running");
    EXPECT_EQ(r.experiment(1)->notes, "");
    EXPECT_EQ(integrity(r), "ok");
  }

  w.set_max_page_count(0);  // space returns
  w.flush();                // the kept records are written, nothing new is needed for it
  const StoreHealth back = w.health();
  EXPECT_TRUE(back.ok) << back.error;
  Store r = Store::open(path_, Store::Mode::kReadOnly);
  EXPECT_EQ(integrity(r), "ok");
  const auto rec = r.experiment(1);
  EXPECT_EQ(rec->status, "stopped");
  EXPECT_EQ(rec->stop_reason, "store failed");
  EXPECT_EQ(rec->notes, "");  // it was refused, and said so
  bool failed_event = false;
  for (const EventRecord& e : r.events(1)) failed_event |= e.kind == "store_failed";
  EXPECT_TRUE(failed_event);
  // Every sample is either stored or counted in a dropped event.
  EXPECT_EQ(static_cast<std::uint64_t>(r.count_samples(1)) + recorded_drops(r, 1, "store write failed"),
            static_cast<std::uint64_t>(pushed));
  EXPECT_EQ(recorded_drops(r, 1, "store write failed"), back.lost);
}

// ---------------------------------------------------------------- 11: a deleted file

struct Deleted {
  std::vector<std::string> suffixes;  // of the files deleted
  std::string name;
};

class DeletedStoreFile : public WriterFaults, public ::testing::WithParamInterface<Deleted> {};

// Deleted while the writer has it open, the file comes back, re-created from the open
// connection, with everything written before and after.
TEST_P(DeletedStoreFile, IsRecreatedWithEverythingWrittenBeforeAndAfter) {
  {
    Writer w(path_, {.flush_every = 10ms});
    w.push(experiment(1));
    for (int i = 0; i < 1000; ++i) w.push(sample(1, i));
    w.flush();
    const FileId before = file_id(path_);
    for (const std::string& s : GetParam().suffixes) ASSERT_TRUE(fs::remove(path_ + s)) << s;
    const auto deleted_at = std::chrono::steady_clock::now();
    for (int i = 1000; i < 2000; ++i) w.push(sample(1, i));
    w.flush();
    // Hang guard only: the writer checks every 200 ms (WriterOptions::watch_every).
    while (!(w.health().recreated > 0 && fs::exists(path_) && file_id(path_) != before) &&
           std::chrono::steady_clock::now() < deleted_at + kHangGuard)
      std::this_thread::sleep_for(5ms);
    std::printf("[ re-created %.0f ms after the delete ]\n",
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - deleted_at).count());
    EXPECT_EQ(w.health().recreated, 1u);
    EXPECT_NE(w.health().incident.find("was deleted"), std::string::npos) << w.health().incident;
    for (int i = 2000; i < 3000; ++i) w.push(sample(1, i));
    w.push(StatusUpdate{1, "finished", 0, 9.0, "duration"});
    w.flush();
    EXPECT_TRUE(w.health().ok) << w.health().error;
  }
  ASSERT_TRUE(fs::exists(path_));
  Store r = Store::open(path_, Store::Mode::kReadOnly);
  EXPECT_EQ(integrity(r), "ok");
  EXPECT_EQ(r.count_samples(1), 3000);
  EXPECT_EQ(r.experiment(1)->status, "finished");
}

INSTANTIATE_TEST_SUITE_P(Files, DeletedStoreFile,
                         ::testing::Values(Deleted{{""}, "db"}, Deleted{{"", "-wal", "-shm"}, "db_wal_shm"},
                                           Deleted{{"-wal"}, "wal"}, Deleted{{"-shm"}, "shm"}),
                         [](const auto& info) { return info.param.name; });

TEST(StoreFiles, ChangesNameTheFileAndWhatHappened) {
  const StoreFiles opened{{true, 1, 10}, {true, 1, 11}, {false, 0, 0}};
  EXPECT_EQ(files_changed(opened, opened, "t.db"), "");
  EXPECT_EQ(files_changed(opened, {{}, {true, 1, 11}, {true, 1, 12}}, "t.db"), "t.db was deleted");
  EXPECT_EQ(files_changed(opened, {{true, 1, 20}, {}, {}}, "t.db"), "t.db was replaced, t.db-wal was deleted");
}

// ---------------------------------------------------------------- 12: a stalled reader

// A download that stops after its first piece (the client never reads on) holds no read
// transaction: the WAL keeps its steady size while the writer goes on, and after a WAL
// that grew, journal_size_limit brings it back.
TEST_F(WriterFaults, AStalledReaderDoesNotPinTheWal) {
  Writer w(path_);
  w.push(experiment(1));
  for (int i = 0; i < 50000; ++i) w.push(sample(1, i));
  w.push(experiment(2));
  w.flush();
  Store reader = Store::open(path_, Store::Mode::kReadOnly);
  std::optional<SampleExporter> ex;
  ex.emplace(reader.samples(1), ExportFormat::kJson);
  std::string piece;
  ASSERT_TRUE(ex->next(piece));  // the first 64 KiB, then nothing more is read
  std::uintmax_t max_wal = 0;
  for (int b = 0; b < 40; ++b) {
    for (int i = 0; i < 5000; ++i) w.push(sample(2, b * 5000 + i));
    w.flush();
    max_wal = std::max(max_wal, wal_size());
  }
  std::printf("[ WAL at most %.1f MB while the reader stalled ]\n", max_wal / 1e6);
  // Steady: about checkpoint_pages (4 MB) plus a batch; 200 000 samples would be ~45 MB.
  EXPECT_LT(max_wal, 12u << 20);
  ex.reset();
  for (int b = 0; b < 4; ++b) {
    for (int i = 0; i < 5000; ++i) w.push(sample(2, 200000 + b * 5000 + i));
    w.flush();
  }
  EXPECT_LT(wal_size(), 12u << 20);
  // The reader, taken up again, still reads every row of its experiment once.
  ex.emplace(reader.samples(1), ExportFormat::kCsv);
  std::string all;
  while (ex->next(all)) {
  }
  EXPECT_EQ(ex->rows(), 50000u);
}

// A WAL that grew (here: a reader that held one snapshot all along) is cut back to the
// journal_size_limit once the reader is gone and the writer goes on.
TEST_F(WriterFaults, AWalThatGrewReturnsToItsSteadySize) {
  Writer w(path_);
  w.push(experiment(1));
  w.flush();
  Store reader = Store::open(path_, Store::Mode::kReadOnly);
  reader.begin();  // one snapshot held across every batch below
  (void)reader.count_samples(1);
  for (int b = 0; b < 30; ++b) {
    for (int i = 0; i < 5000; ++i) w.push(sample(1, b * 5000 + i));
    w.flush();
  }
  const std::uintmax_t grown = wal_size();
  EXPECT_GT(grown, 16u << 20) << "the held snapshot should have pinned the WAL";
  reader.commit();
  for (int b = 0; b < 6; ++b) {
    for (int i = 0; i < 5000; ++i) w.push(sample(1, 150000 + b * 5000 + i));
    w.flush();
    std::this_thread::sleep_for(200ms);  // lets the checkpoint (at most every 1 s) run; not asserted
  }
  std::printf("[ WAL %.1f MB while pinned, %.1f MB after ]\n", grown / 1e6, wal_size() / 1e6);
  EXPECT_LT(wal_size(), 12u << 20);
}

}  // namespace
}  // namespace testbed::db
