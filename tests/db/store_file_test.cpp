// db::Store on files: WAL, read-only stores, a reader beside the writer, files that are
// not stores, and the ingest rate (printed, not asserted).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <string>
#include <thread>

#include "db/sqlite_util.h"
#include "db/store.h"
#include "tests/db/store_test_util.h"

namespace testbed::db {
namespace {

using test::experiment_record;
using test::sample_record;
using test::TempStore;

// The DbError message of opening `path`, or "" when it opens.
std::string open_error(const std::string& path, Store::Mode mode = Store::Mode::kReadWrite) {
  try {
    Store::open(path, mode);
  } catch (const DbError& e) {
    return e.what();
  }
  return "";
}

std::string journal_mode(sqlite3* db) {
  Stmt q(db, "PRAGMA journal_mode", "q");
  q.step();
  return q.text(0);
}

void write_file(const std::string& path, const std::string& content) {
  std::ofstream(path, std::ios::binary) << content;
}

TEST(StoreFileTest, NewFileIsWalWithForeignKeys) {
  TempStore f;
  Store s = Store::open(f.path());
  EXPECT_EQ(s.schema_version(), kSchemaVersion);
  EXPECT_EQ(journal_mode(s.handle()), "wal");
  Stmt fk(s.handle(), "PRAGMA foreign_keys", "q");
  fk.step();
  EXPECT_EQ(fk.int64(0), 1);
  Stmt sync(s.handle(), "PRAGMA synchronous", "q");
  sync.step();
  EXPECT_EQ(sync.int64(0), 1);  // NORMAL
}

TEST(StoreFileTest, ReadOnlyStoreReadsAndRefusesWrites) {
  TempStore f;
  {
    Store w = Store::open(f.path());
    w.insert_experiment(experiment_record(1, "running"));
    w.insert_sample(sample_record(1, "a", 0, 0));
  }
  Store r = Store::open(f.path(), Store::Mode::kReadOnly);
  EXPECT_EQ(r.count_samples(1), 1);
  EXPECT_EQ(r.experiment(1)->name, experiment_record(1, "running").name);
  r.begin();  // a read snapshot
  EXPECT_EQ(r.count_experiments(), 1);
  r.commit();
  try {
    r.insert_sample(sample_record(1, "a", 1, 1));
    ADD_FAILURE() << "a read-only store wrote";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find("readonly"), std::string::npos) << e.what();
  }
  EXPECT_THROW(r.set_notes(1, "x"), DbError);
  EXPECT_EQ(r.count_samples(1), 1);
}

// One thread writes 200k samples in transactions of 1000 while another, with its own
// read-only store, counts and reads: it sees whole transactions only, never fewer rows
// than before, and never an error.
TEST(StoreFileTest, ReaderSeesConsistentPrefixWhileWriterWrites) {
  constexpr int kTotal = 200'000, kBatch = 1000;
  TempStore f;
  Store writer = Store::open(f.path());
  writer.insert_experiment(experiment_record(1, "running"));
  Store reader = Store::open(f.path(), Store::Mode::kReadOnly);

  std::atomic<bool> done{false};
  std::string writer_error, reader_error;
  int reads = 0;
  std::thread w([&] {
    try {
      for (int i = 0; i < kTotal; i += kBatch) {
        writer.begin();
        for (int k = i; k < i + kBatch; ++k)
          writer.insert_sample(sample_record(1, "a", 1e-3 * k, k));
        writer.commit();
      }
    } catch (const DbError& e) {
      writer_error = e.what();
    }
    done = true;
  });
  std::thread r([&] {
    try {
      std::int64_t last = 0;
      while (true) {
        const bool finished = done.load();  // then one more read sees everything
        reader.begin();                     // one snapshot for the count and the read
        const std::int64_t n = reader.count_samples(1);
        ASSERT_GE(n, last);
        ASSERT_EQ(n % kBatch, 0) << "a partial transaction is visible";
        if (n > 0) {  // the last 10 rows, by time
          SampleCursor c = reader.samples(1, {"a", 1e-3 * static_cast<double>(n - 10), {}});
          SampleRecord s;
          std::int64_t seq = n - 10, rows = 0;
          while (c.next(s)) {
            ASSERT_EQ(s.seq, seq++);
            ++rows;
          }
          ASSERT_EQ(rows, 10);
        }
        reader.commit();
        last = n;
        ++reads;
        if (finished) break;
      }
      ASSERT_EQ(last, kTotal);
    } catch (const DbError& e) {
      reader_error = e.what();
    }
  });
  w.join();
  r.join();
  EXPECT_EQ(writer_error, "");
  EXPECT_EQ(reader_error, "");
  EXPECT_GT(reads, 1);
  EXPECT_EQ(writer.count_samples(1), kTotal);
}

TEST(StoreFileTest, ConcurrentOpensOfANewFileBothSucceed) {
  TempStore f;
  std::string errors[2];
  std::thread a([&] { errors[0] = open_error(f.path()); });
  std::thread b([&] { errors[1] = open_error(f.path()); });
  a.join();
  b.join();
  EXPECT_EQ(errors[0], "");
  EXPECT_EQ(errors[1], "");
  EXPECT_EQ(Store::open(f.path()).schema_version(), kSchemaVersion);
}

TEST(StoreFileTest, TextFileIsNotAStore) {
  TempStore f;
  write_file(f.path(), "t,agent,x,y\n0,a,1,2\n");
  const std::string err = open_error(f.path());
  EXPECT_NE(err.find(f.path()), std::string::npos) << err;
  EXPECT_NE(err.find("not an SQLite database"), std::string::npos) << err;
  EXPECT_NE(open_error(f.path(), Store::Mode::kReadOnly).find("not an SQLite database"),
            std::string::npos);
}

TEST(StoreFileTest, EmptyFileBecomesAStore) {
  TempStore f;
  write_file(f.path(), "");
  EXPECT_NE(open_error(f.path(), Store::Mode::kReadOnly).find("no testbed store"),
            std::string::npos);
  EXPECT_EQ(Store::open(f.path()).schema_version(), kSchemaVersion);
}

TEST(StoreFileTest, NewerSchemaIsRefused) {
  TempStore f;
  {
    Store s = Store::open(f.path());
    s.insert_experiment(experiment_record(1, "finished"));
    exec(s.handle(), "PRAGMA user_version = 3", "set version");
  }
  for (auto mode : {Store::Mode::kReadWrite, Store::Mode::kReadOnly}) {
    const std::string err = open_error(f.path(), mode);
    EXPECT_NE(err.find("written by a newer testbed"), std::string::npos) << err;
  }
}

TEST(StoreFileTest, ForeignDatabaseIsRefusedAndLeftAlone) {
  TempStore f;
  {
    DbHandle db = open_db(f.path(), SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
    exec(db.get(), "CREATE TABLE inventory (item TEXT); INSERT INTO inventory VALUES ('bolt')",
         "q");
  }
  const std::string err = open_error(f.path());
  EXPECT_NE(err.find("not a testbed store"), std::string::npos) << err;
  EXPECT_NE(err.find("inventory"), std::string::npos) << err;
  EXPECT_NE(open_error(f.path(), Store::Mode::kReadOnly).find("not a testbed store"),
            std::string::npos);
  DbHandle db = open_db(f.path(), SQLITE_OPEN_READONLY);
  EXPECT_EQ(journal_mode(db.get()), "delete");  // not switched to WAL
  Stmt q(db.get(), "SELECT count(*) FROM sqlite_master", "q");
  q.step();
  EXPECT_EQ(q.int64(0), 1);
}

TEST(StoreFileTest, MissingFileCannotBeOpenedReadOnly) {
  TempStore f;
  const std::string err = open_error(f.path(), Store::Mode::kReadOnly);
  EXPECT_NE(err.find("unable to open"), std::string::npos) << err;
}

// Not an assertion: the figure docs/database.md quotes (run the release build).
TEST(StoreFileTest, IngestRate) {
  constexpr int kTotal = 200'000, kBatch = 1000;
  TempStore f;
  Store s = Store::open(f.path());
  s.insert_experiment(experiment_record(1, "running"));
  std::vector<SampleRecord> rows;
  const char* const agents[] = {"a1", "a2", "a3", "a4", "a5"};  // interleaved as they arrive
  for (int k = 0; k < kTotal; ++k)
    rows.push_back(sample_record(1, agents[k % 5], 2e-3 * (k / 5), k / 5));
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  for (int i = 0; i < kTotal; i += kBatch) {
    s.begin();
    for (int k = i; k < i + kBatch; ++k) s.insert_sample(rows[k]);
    s.commit();
  }
  const double cpu = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "[ ingest   ] %d samples (5 agents) in %d-row transactions into a WAL file: "
      "%.0f samples/s (%.0f per CPU second, %.2f us each)\n",
      kTotal, kBatch, kTotal / wall, kTotal / cpu, cpu / kTotal * 1e6);
  EXPECT_EQ(s.count_samples(1), kTotal);
}

}  // namespace
}  // namespace testbed::db
