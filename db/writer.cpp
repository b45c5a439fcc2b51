#include "db/writer.h"

#include <chrono>
#include <cstdio>

#include "db/sqlite_util.h"

namespace testbed::db {

namespace {
bool bulk(const Record& r) {
  return std::holds_alternative<SampleRecord>(r) || std::holds_alternative<ReferenceRecord>(r);
}
double wall_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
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
    : store_(Store::open(path)), opt_(options), last_checkpoint_(std::chrono::steady_clock::now()) {
  if (opt_.checkpoint != Checkpoint::kSqlite) {
    // SQLite's automatic checkpoint runs inside COMMIT; we run ours between batches.
    exec(store_.handle(), "PRAGMA wal_autocheckpoint = 0", "disable automatic checkpoints");
    // After the PRAGMA, which would remove it: counts the WAL's pages after each commit.
    sqlite3_wal_hook(store_.handle(), &Writer::on_wal_commit, this);
  }
  thread_ = std::thread([this] { run(); });
}

Writer::~Writer() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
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
  // A failed checkpoint loses nothing (the commits are in the WAL): say so, try again later.
  if (const std::string err = passive_checkpoint(store_.handle()); !err.empty())
    std::fprintf(stderr, "testbed: store: %s\n", err.c_str());
  last_checkpoint_ = now;
  wal_grew_ = false;
}

void Writer::push(Record r) {
  std::unique_lock lock(mu_);
  if (bulk(r) && queued_bulk_ >= opt_.max_queued) {
    const std::int64_t exp = std::holds_alternative<SampleRecord>(r) ? std::get<SampleRecord>(r).experiment
                                                                     : std::get<ReferenceRecord>(r).experiment;
    const double t = std::holds_alternative<SampleRecord>(r) ? std::get<SampleRecord>(r).t
                                                             : std::get<ReferenceRecord>(r).t;
    auto& d = drops_[exp];
    ++d.first;
    d.second = t;
    ++dropped_total_;
    return;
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
  const std::uint64_t target = pushed_seq_;
  wake_ = true;
  cv_.notify_all();
  flushed_.wait(lock, [&] { return committed_seq_ >= target; });
}

std::string Writer::last_error() const {
  std::lock_guard lock(mu_);
  return last_error_;
}

void Writer::run() {
  std::vector<Record> batch;
  std::map<std::int64_t, std::pair<std::uint64_t, double>> drops;
  for (;;) {
    std::uint64_t upto = 0;
    bool stopping = false;
    {
      std::unique_lock lock(mu_);
      cv_.wait_for(lock, opt_.flush_every, [&] { return stop_ || wake_; });
      wake_ = false;
      batch.swap(queue_);
      drops.swap(drops_);
      queued_bulk_ = 0;
      upto = pushed_seq_;
      stopping = stop_;
    }
    if (!batch.empty() || !drops.empty()) write_batch(batch, drops);
    batch.clear();
    drops.clear();
    {
      std::lock_guard lock(mu_);
      committed_seq_ = upto;
    }
    flushed_.notify_all();
    if (stopping) {
      std::lock_guard lock(mu_);
      if (queue_.empty() && drops_.empty()) return;
    }
    checkpoint_if_due();  // after flushed_: a flush() does not wait for it
  }
}

void Writer::write_batch(std::vector<Record>& batch,
                         std::map<std::int64_t, std::pair<std::uint64_t, double>>& drops) {
  try {
    store_.begin();
    for (Record& r : batch) write_one(r);
    for (const auto& [exp, d] : drops) {
      EventRecord e;
      e.experiment = exp;
      e.t = d.second;
      e.wall = wall_now();
      e.kind = "dropped";
      e.detail = "{\"samples\": " + std::to_string(d.first) + ", \"reason\": \"store queue full\"}";
      Record rec = e;
      write_one(rec);
    }
    store_.commit();
    ++batches_;
  } catch (const DbError& e) {
    ++errors_;
    {
      std::lock_guard lock(mu_);
      last_error_ = e.what();
    }
    std::fprintf(stderr, "testbed: store: batch failed: %s\n", e.what());
    try {
      store_.rollback();
    } catch (const DbError&) {
    }
  }
  for (auto& c : completions_) c();
  completions_.clear();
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
              completions_.push_back([done = std::move(rec.done), ok, id = rec.id] {
                done(ok, ok ? "" : "no experiment " + std::to_string(id));
              });
            rec.done = nullptr;
          }
        },
        r);
    ++written_;
  } catch (const DbError& e) {
    // One refused record (a constraint or the immutability trigger) does not cost the batch.
    ++errors_;
    if (auto* a = std::get_if<AnnotationUpdate>(&r); a && a->done)
      completions_.push_back([done = std::move(a->done), what = std::string(e.what())] { done(false, what); });
    std::lock_guard lock(mu_);
    last_error_ = e.what();
  }
}

}  // namespace testbed::db
