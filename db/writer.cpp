#include "db/writer.h"

#include <chrono>
#include <cstdio>

#include "db/sqlite_util.h"

namespace testbed::db {

namespace {

constexpr std::size_t kMaxRetained = 100'000;  // records kept from failed batches
constexpr const char* kQueueFull = "store queue full";
constexpr const char* kStoreFailed = "store write failed";
constexpr const char* kRecreate = "re-create the store file";

bool bulk(const Record& r) {
  return std::holds_alternative<SampleRecord>(r) || std::holds_alternative<ReferenceRecord>(r);
}
// The experiment and t of a sample or reference.
std::pair<std::int64_t, double> bulk_key(const Record& r) {
  if (const auto* s = std::get_if<SampleRecord>(&r)) return {s->experiment, s->t};
  const auto& ref = std::get<ReferenceRecord>(r);
  return {ref.experiment, ref.t};
}
bool ends_experiment(const StatusUpdate& u) {
  return u.status != "created" && u.status != "running";
}
double wall_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}
void add(Writer::DropMap& into, const Writer::DropMap& from) {
  for (const auto& [key, d] : from) {
    auto& x = into[key];
    x.count += d.count;
    x.t = std::max(x.t, d.t);
  }
}
// PRAGMA wal_checkpoint(PASSIVE): copies what no reader still needs, waits for nobody.
// Returns "" or what went wrong; SQLITE_BUSY (another connection is checkpointing) is fine.
std::string passive_checkpoint(sqlite3* db) {
  const int rc = sqlite3_wal_checkpoint_v2(db, nullptr, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
  if (rc == SQLITE_OK || (rc & 0xff) == SQLITE_BUSY) return "";
  return std::string("WAL checkpoint: ") + sqlite3_errmsg(db);
}
}  // namespace

Writer::Writer(const std::string& path, WriterOptions options)
    : path_(path),
      store_(Store::open(path)),
      opt_(options),
      max_pages_(options.max_page_count),
      last_watch_(std::chrono::steady_clock::now()),
      last_checkpoint_(std::chrono::steady_clock::now()) {
  open_store();
  thread_ = std::thread([this] { run(); });
}

Writer::~Writer() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  room_.notify_all();
  thread_.join();
}

// The writer's settings on a connection just opened.
void Writer::open_store() {
  if (opt_.checkpoint != Checkpoint::kSqlite) {
    // SQLite's automatic checkpoint runs inside COMMIT; we run ours between batches.
    exec(store_.handle(), "PRAGMA wal_autocheckpoint = 0", "disable automatic checkpoints");
    // After the PRAGMA, which would remove it: counts the WAL's pages after each commit.
    sqlite3_wal_hook(store_.handle(), &Writer::on_wal_commit, this);
  }
  const std::string limit = "PRAGMA journal_size_limit = " + std::to_string(opt_.wal_size_limit);
  exec(store_.handle(), limit.c_str(), "set journal_size_limit");
  max_pages_applied_ = 0;
}

int Writer::on_wal_commit(void* self, sqlite3*, const char*, int pages) {
  auto* w = static_cast<Writer*>(self);
  w->wal_pages_ = pages;
  w->wal_grew_ = true;
  return SQLITE_OK;
}

void Writer::checkpoint_if_due() {
  if (opt_.checkpoint != Checkpoint::kBetweenBatches || !wal_grew_) return;
  const auto now = std::chrono::steady_clock::now();
  if (wal_pages_ < opt_.checkpoint_pages && now - last_checkpoint_ < opt_.checkpoint_every) return;
  // A failed checkpoint loses nothing (the commits are in the WAL): say so (once), try again later.
  if (const std::string err = passive_checkpoint(store_.handle()); !err.empty() && err != last_reported_) {
    std::fprintf(stderr, "testbed: store: %s\n", err.c_str());
    last_reported_ = err;
  }
  last_checkpoint_ = now;
  wal_grew_ = false;
}

// The store's path names another file than the one open (deleted, replaced): put a copy
// of what the connection holds back there, and go on writing in it.
void Writer::watch_file() {
  const auto now = std::chrono::steady_clock::now();
  if (now - last_watch_ < opt_.watch_every) return;
  last_watch_ = now;
  const std::string what = files_changed(store_.opened_files(), store_files(path_), path_);
  if (what.empty()) return;
  try {
    store_.recreate_at(path_);
    store_ = Store::open(path_);
    open_store();
    const std::string incident = what + " while the writer had it open; re-created from its open connection";
    std::fprintf(stderr, "testbed: store: %s\n", incident.c_str());
    std::lock_guard lock(mu_);
    ++health_.recreated;
    health_.incident = incident;
    health_.incident_at = wall_now();
    if (health_.error.starts_with(kRecreate)) {  // an earlier attempt had failed
      health_.ok = true;
      health_.disk_full = false;
      health_.error.clear();
      health_.failed_since = 0;
    }
  } catch (const DbError& e) {
    // The data is still in the open connection, but nothing written from now on would
    // outlive it: a failure, until the file can be re-created (tried again next time).
    const std::string err = std::string(kRecreate) + " (" + what + "): " + e.what();
    if (err != last_reported_) std::fprintf(stderr, "testbed: store: %s\n", err.c_str());
    last_reported_ = err;
    std::lock_guard lock(mu_);
    if (health_.ok) health_.failed_since = wall_now();
    health_.ok = false;
    health_.disk_full = e.disk_full();
    health_.error = err;
  }
}

void Writer::push(Record r) {
  std::unique_lock lock(mu_);
  if (bulk(r) && queued_bulk_ >= opt_.max_queued) {
    if (opt_.wait_when_full) {  // offline: the producer waits for the writer
      wake_ = true;
      cv_.notify_one();
      room_.wait(lock, [&] { return queued_bulk_ < opt_.max_queued || stop_; });
    } else {
      const auto [exp, t] = bulk_key(r);
      auto& d = drops_[{exp, kQueueFull}];
      ++d.count;
      d.t = t;
      ++dropped_total_;
      return;
    }
  }
  if (bulk(r)) ++queued_bulk_;
  queue_.push_back(std::move(r));
  ++pushed_seq_;
  if (queue_.size() % 16384 == 0) {  // a big backlog: write it now rather than at the tick
    wake_ = true;
    lock.unlock();
    cv_.notify_one();
  }
}

void Writer::flush() {
  std::unique_lock lock(mu_);
  const std::uint64_t target = pushed_seq_, round = rounds_;
  wake_ = true;
  cv_.notify_all();
  flushed_.wait(lock, [&] { return committed_seq_ >= target && rounds_ > round; });
}

std::string Writer::last_error() const {
  std::lock_guard lock(mu_);
  return last_error_;
}

StoreHealth Writer::health() const {
  std::lock_guard lock(mu_);
  return health_;
}

void Writer::run() {
  std::vector<Record> fresh, batch;
  DropMap drops;
  for (;;) {
    std::uint64_t upto = 0;
    bool stopping = false;
    {
      std::unique_lock lock(mu_);
      cv_.wait_for(lock, opt_.flush_every, [&] { return stop_ || wake_; });
      wake_ = false;
      fresh.swap(queue_);
      drops.swap(drops_);
      queued_bulk_ = 0;
      upto = pushed_seq_;
      stopping = stop_;
    }
    room_.notify_all();
    // What failed batches kept goes first: it happened first.
    batch.swap(retry_);
    batch.insert(batch.end(), std::make_move_iterator(fresh.begin()), std::make_move_iterator(fresh.end()));
    fresh.clear();
    if (!batch.empty() || !drops.empty() || !lost_.empty()) write_batch(batch, drops);
    batch.clear();
    drops.clear();
    {
      std::lock_guard lock(mu_);
      committed_seq_ = upto;
      ++rounds_;
    }
    flushed_.notify_all();
    if (stopping) {
      std::lock_guard lock(mu_);
      if (queue_.empty() && drops_.empty()) {
        if (!retry_.empty())
          std::fprintf(stderr,
                       "testbed: store: %zu records could not be written (%s); the store keeps "
                       "what it had, and the next testbed-server marks an unfinished experiment aborted\n",
                       retry_.size(), health_.error.c_str());
        return;
      }
    }
    checkpoint_if_due();  // after flushed_: a flush() does not wait for it
    watch_file();
  }
}

// The drop events of `experiment` (-1: all) still in `drops`, which then forgets them.
void Writer::write_drops(DropMap& drops, std::int64_t experiment) {
  for (auto it = drops.begin(); it != drops.end();) {
    if (experiment >= 0 && it->first.first != experiment) {
      ++it;
      continue;
    }
    EventRecord e;
    e.experiment = it->first.first;
    e.t = it->second.t;
    e.wall = wall_now();
    e.kind = "dropped";
    e.detail = "{\"samples\": " + std::to_string(it->second.count) + ", \"reason\": \"" + it->first.second + "\"}";
    Record rec = e;
    write_one(rec);
    it = drops.erase(it);
  }
}

void Writer::write_batch(std::vector<Record>& batch, DropMap& drops) {
  try {
    if (const int pages = max_pages_; pages != max_pages_applied_) {
      const std::string sql = "PRAGMA max_page_count = " + std::to_string(pages > 0 ? pages : 2147483646);
      exec(store_.handle(), sql.c_str(), "set max_page_count");
      max_pages_applied_ = pages;
    }
    DropMap pending = lost_;  // written in this batch, or kept if it fails
    add(pending, drops);
    store_.begin();
    for (Record& r : batch) {
      // An experiment's drops are recorded before its end: after it, its record is frozen.
      if (const auto* u = std::get_if<StatusUpdate>(&r); u && ends_experiment(*u)) write_drops(pending, u->id);
      write_one(r);
    }
    write_drops(pending, -1);
    store_.commit();
    ++batches_;
    lost_.clear();
    std::lock_guard lock(mu_);
    if (!health_.ok && !health_.error.starts_with(kRecreate)) {
      std::fprintf(stderr, "testbed: store: writing again after %.1f s; %llu samples lost in all (recorded as dropped events)\n",
                   wall_now() - health_.failed_since, static_cast<unsigned long long>(health_.lost));
      health_.ok = true;
      health_.disk_full = false;
      health_.error.clear();
      health_.failed_since = 0;
      last_reported_.clear();
    }
  } catch (const DbError& e) {
    batch_failed(e, batch, drops);
  }
  for (auto& c : completions_) c.done(c.outcome);
  completions_.clear();
}

// The store failed in this batch: nothing of it is written. Samples and references are
// counted lost; every other record is kept for the next batch, except annotations, which
// are answered as failed (their caller is waiting).
void Writer::batch_failed(const DbError& e, std::vector<Record>& batch, DropMap& drops) {
  ++errors_;
  try {
    store_.rollback();
  } catch (const DbError&) {  // SQLite may have rolled back already
  }
  const WriteOutcome failed{e.disk_full() ? WriteOutcome::Result::kDiskFull : WriteOutcome::Result::kStoreFailed,
                            e.what()};
  for (auto& c : completions_) c.outcome = failed;
  std::uint64_t lost = 0;
  for (Record& r : batch) {
    if (bulk(r)) {
      const auto [exp, t] = bulk_key(r);
      auto& d = lost_[{exp, kStoreFailed}];
      ++d.count;
      d.t = std::max(d.t, t);
      ++lost;
    } else if (auto* a = std::get_if<AnnotationUpdate>(&r)) {
      if (a->done) completions_.push_back({std::move(a->done), failed});
    } else if (retry_.size() < kMaxRetained) {
      retry_.push_back(std::move(r));
    }
  }
  add(lost_, drops);
  std::lock_guard lock(mu_);
  last_error_ = e.what();
  if (health_.ok) health_.failed_since = wall_now();
  health_.ok = false;
  health_.disk_full = e.disk_full();
  health_.error = e.what();
  ++health_.failures;
  health_.lost += lost;
  if (last_reported_ != health_.error) {
    std::fprintf(stderr, "testbed: store: cannot write (%s): samples are being lost; %zu other records kept to write when it can\n",
                 e.what(), retry_.size());
    last_reported_ = health_.error;
  }
}

void Writer::write_one(Record& r) {
  try {
    std::visit(
        [&](auto& rec) {
          using T = std::decay_t<decltype(rec)>;
          if constexpr (std::is_same_v<T, ExperimentRecord>) store_.insert_experiment(rec);
          else if constexpr (std::is_same_v<T, AgentRecord>) store_.insert_agent(rec);
          else if constexpr (std::is_same_v<T, StatusUpdate>)
            store_.update_status(rec.id, rec.status, rec.started, rec.ended, rec.stop_reason);
          else if constexpr (std::is_same_v<T, ReferenceRecord>) store_.insert_reference(rec);
          else if constexpr (std::is_same_v<T, SampleRecord>) store_.insert_sample(rec);
          else if constexpr (std::is_same_v<T, EventRecord>) store_.insert_event(rec);
          else if constexpr (std::is_same_v<T, AnnotationUpdate>) {
            bool ok = true;
            if (rec.notes) ok = store_.set_notes(rec.id, *rec.notes);
            if (ok && rec.tags) ok = store_.set_tags(rec.id, *rec.tags);
            // Told after the commit, so that what it reads next includes the change.
            if (rec.done)
              completions_.push_back(
                  {std::move(rec.done),
                   ok ? WriteOutcome{}
                      : WriteOutcome{WriteOutcome::Result::kNotFound, "no experiment " + std::to_string(rec.id)}});
            rec.done = nullptr;
          }
        },
        r);
    ++written_;
  } catch (const DbError& e) {
    if (e.store_failed()) throw;  // the whole batch: write_batch
    // One refused record (a constraint or the immutability trigger) does not cost the batch.
    ++errors_;
    if (auto* a = std::get_if<AnnotationUpdate>(&r); a && a->done)
      completions_.push_back({std::move(a->done), {WriteOutcome::Result::kRefused, e.what()}});
    std::lock_guard lock(mu_);
    last_error_ = e.what();
  }
}

}  // namespace testbed::db
