// The store's one writer thread. Producers (the server's network thread, the offline
// simulator) push records without waiting on the disk; the writer commits them in
// batched transactions at least every flush interval. When the queue is full, samples
// and references are dropped and counted, and a `dropped` event records how many:
// never a silent loss, never a stalled control stream (offline, with wait_when_full,
// push() waits for room instead). Other records are never dropped.
//
// When the store itself fails (disk full, I/O error: docs/database.md, "Faults"), the
// batch is rolled back, health() says so at once, and the writer tries again every
// flush interval: samples and references of the failed batches are lost (counted, and
// a `dropped` event once the store writes again), every other record is kept and
// written when it can be (the end of an experiment, its events), annotations are
// answered as failed. A store file deleted or replaced under the writer is noticed
// within watch_every and re-created from the open connection, which still holds
// everything (Store::recreate_at).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "db/store.h"

namespace testbed::db {

struct StatusUpdate {
  std::int64_t id = 0;
  std::string status;
  double started = 0, ended = 0;
  std::string stop_reason;
};

// What became of a write that was waited for.
struct WriteOutcome {
  enum class Result {
    kOk,           // committed
    kNotFound,     // no such experiment
    kRefused,      // the store refused the record (a constraint)
    kStoreFailed,  // the store failed (I/O error, file gone): nothing was written
    kDiskFull,     // the disk is full: nothing was written
  };
  Result result = Result::kOk;
  std::string error;  // "" when ok
  bool ok() const { return result == Result::kOk; }
};

// Notes and/or tags of one experiment; `done` is called on the writer thread, after the
// commit (or its failure).
struct AnnotationUpdate {
  std::int64_t id = 0;
  std::optional<std::string> notes;
  std::optional<std::vector<std::string>> tags;
  std::function<void(const WriteOutcome&)> done;
};

using Record = std::variant<ExperimentRecord, AgentRecord, StatusUpdate, ReferenceRecord,
                            SampleRecord, EventRecord, AnnotationUpdate>;

// Who copies the write-ahead log back into the database file (a WAL checkpoint, two
// fsyncs with synchronous = NORMAL). Measured in bench/store_bench.cpp; docs/performance.md.
enum class Checkpoint {
  kSqlite,          // SQLite's automatic one, inside the COMMIT that takes the WAL past 1000 pages
  kBetweenBatches,  // passive, by the writer thread after a batch: see checkpoint_every / _pages
};

struct WriterOptions {
  std::size_t max_queued = 500'000;  // samples + references waiting; more are dropped
  std::chrono::milliseconds flush_every{50};
  Checkpoint checkpoint = Checkpoint::kBetweenBatches;
  // kBetweenBatches: after a batch that left the WAL longer, once checkpoint_every has
  // passed since the last checkpoint or the WAL holds checkpoint_pages pages (4 KiB each),
  // whichever comes first. 1000 pages is SQLite's own threshold: the WAL stays as small as
  // with kSqlite (unless a reader holds an old snapshot all along, as with SQLite's), and
  // at low rates a power loss can take back at most checkpoint_every of commits.
  std::chrono::milliseconds checkpoint_every{1000};
  int checkpoint_pages = 1000;
  // PRAGMA journal_size_limit [bytes]: when the WAL restarts after a checkpoint it is cut
  // back to this, so a WAL that grew (a long read, a big batch) returns to its steady size.
  std::int64_t wal_size_limit = 8 << 20;
  // Offline (testbed-sim): push() waits for room in the queue rather than dropping.
  bool wait_when_full = false;
  // How often the writer checks that the store's path still names the file it has open.
  std::chrono::milliseconds watch_every{200};
  // Tests: PRAGMA max_page_count, a store "full" at that many pages (0: SQLite's default).
  int max_page_count = 0;
};

// The store as the writer last found it (Writer::health(), GET /api/store).
struct StoreHealth {
  bool ok = true;               // the last batch was committed
  bool disk_full = false;       // the failure is SQLITE_FULL
  std::string error;            // what failed ("" when ok)
  double failed_since = 0;      // Unix time [s] the failure began (0 when ok)
  std::uint64_t failures = 0;   // failed batches so far
  std::uint64_t lost = 0;       // samples and references lost to failures so far
  std::uint64_t recreated = 0;  // times the store file was re-created after it vanished
  std::string incident;         // the last re-creation, in words ("" if none)
  double incident_at = 0;       // its Unix time [s]
};

class Writer {
 public:
  // Opens (creating or migrating) the store at `path`; throws DbError.
  explicit Writer(const std::string& path, WriterOptions options = {});
  ~Writer();  // commits everything queued, then joins
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Never blocks on the disk, unless wait_when_full (then it waits for room).
  void push(Record r);
  // Returns once everything pushed before has been written, or has failed to be, and
  // the writer has made at least one attempt since the call (records kept from failed
  // batches included).
  void flush();

  std::uint64_t written() const { return written_; }
  std::uint64_t dropped() const { return dropped_total_; }  // queue full
  std::uint64_t batches() const { return batches_; }
  std::uint64_t errors() const { return errors_; }  // refused records and failed batches
  std::string last_error() const;
  StoreHealth health() const;
  // Tests: a new max_page_count, applied before the next batch (0: SQLite's default).
  void set_max_page_count(int pages) { max_pages_ = pages; }

  // Samples (or references) lost, per experiment and reason: how many, the last one's t.
  struct Drops {
    std::uint64_t count = 0;
    double t = 0;
  };
  using DropMap = std::map<std::pair<std::int64_t, std::string>, Drops>;

 private:
  void open_store();
  void run();
  void write_batch(std::vector<Record>& batch, DropMap& drops);
  void write_one(Record& r);
  void write_drops(DropMap& drops, std::int64_t experiment);  // -1: all
  void batch_failed(const DbError& e, std::vector<Record>& batch, DropMap& drops);
  void checkpoint_if_due();
  void watch_file();
  static int on_wal_commit(void* self, sqlite3* db, const char* name, int pages);

  std::string path_;
  Store store_;
  WriterOptions opt_;
  mutable std::mutex mu_;
  std::condition_variable cv_, flushed_, room_;
  std::vector<Record> queue_;
  std::size_t queued_bulk_ = 0;  // samples + references in queue_
  DropMap drops_;                // queue full, since the last batch
  std::uint64_t pushed_seq_ = 0, committed_seq_ = 0;
  std::uint64_t rounds_ = 0;  // the writer's loops so far
  bool stop_ = false;
  bool wake_ = false;  // flush() asked, or the queue grew large
  std::string last_error_;
  StoreHealth health_;  // under mu_
  std::atomic<std::uint64_t> written_{0}, dropped_total_{0}, batches_{0}, errors_{0};
  std::atomic<int> max_pages_{0};
  // Writer thread only: records kept from failed batches, written first when the store
  // writes again (never samples or references, never annotations), and what was lost.
  std::vector<Record> retry_;
  DropMap lost_;
  int max_pages_applied_ = 0;
  std::chrono::steady_clock::time_point last_watch_;
  std::string last_reported_;  // the failure last said on stderr
  // Writer thread only: the WAL's size after the last commit [pages], whether it grew
  // since the last checkpoint, and when that was.
  int wal_pages_ = 0;
  bool wal_grew_ = false;
  std::chrono::steady_clock::time_point last_checkpoint_;
  struct Completion {
    std::function<void(const WriteOutcome&)> done;
    WriteOutcome outcome;
  };
  std::vector<Completion> completions_;  // writer thread only
  std::thread thread_;
};

}  // namespace testbed::db
