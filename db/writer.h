// The store's one writer thread. Producers (the server's network thread, the offline
// simulator) push records without waiting on the disk; the writer commits them in
// batched transactions at least every flush interval. When the queue is full, samples
// and references are dropped and counted, and a `dropped` event records how many:
// never a silent loss, never a stalled control stream. Other records are never dropped.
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

// Notes and/or tags of one experiment; `done(ok, error)` is called on the writer thread.
struct AnnotationUpdate {
  std::int64_t id = 0;
  std::optional<std::string> notes;
  std::optional<std::vector<std::string>> tags;
  std::function<void(bool ok, const std::string& error)> done;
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
};

class Writer {
 public:
  // Opens (creating or migrating) the store at `path`; throws DbError.
  explicit Writer(const std::string& path, WriterOptions options = {});
  ~Writer();  // commits everything queued, then joins
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  void push(Record r);  // never blocks on the disk
  void flush();         // returns once everything pushed before is committed

  std::uint64_t written() const { return written_; }
  std::uint64_t dropped() const { return dropped_total_; }
  std::uint64_t batches() const { return batches_; }
  std::uint64_t errors() const { return errors_; }
  std::string last_error() const;

 private:
  void run();
  void write_batch(std::vector<Record>& batch, std::map<std::int64_t, std::pair<std::uint64_t, double>>& drops);
  void write_one(Record& r);
  void checkpoint_if_due();
  static int on_wal_commit(void* self, sqlite3* db, const char* name, int pages);

  Store store_;
  WriterOptions opt_;
  mutable std::mutex mu_;
  std::condition_variable cv_, flushed_;
  std::vector<Record> queue_;
  std::size_t queued_bulk_ = 0;                  // samples + references in queue_
  std::map<std::int64_t, std::pair<std::uint64_t, double>> drops_;  // experiment → (count, last t)
  std::uint64_t pushed_seq_ = 0, committed_seq_ = 0;
  bool stop_ = false;
  bool wake_ = false;  // flush() asked, or the queue grew large
  std::string last_error_;
  std::atomic<std::uint64_t> written_{0}, dropped_total_{0}, batches_{0}, errors_{0};
  // Writer thread only: the WAL's size after the last commit [pages], whether it grew
  // since the last checkpoint, and when that was.
  int wal_pages_ = 0;
  bool wal_grew_ = false;
  std::chrono::steady_clock::time_point last_checkpoint_;
  std::vector<std::function<void()>> completions_;  // writer thread only
  std::thread thread_;
};

}  // namespace testbed::db
