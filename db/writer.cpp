#include "db/writer.h"

#include <chrono>
#include <cstdio>

namespace testbed::db {

namespace {
bool bulk(const Record& r) {
  return std::holds_alternative<SampleRecord>(r) || std::holds_alternative<ReferenceRecord>(r);
}
double wall_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}
}  // namespace

Writer::Writer(const std::string& path, WriterOptions options)
    : store_(Store::open(path)), opt_(options), thread_([this] { run(); }) {}

Writer::~Writer() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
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
            if (rec.done) rec.done(ok, ok ? "" : "no experiment " + std::to_string(rec.id));
            rec.done = nullptr;
          }
        },
        r);
    ++written_;
  } catch (const DbError& e) {
    // One refused record (a constraint or the immutability trigger) does not cost the batch.
    ++errors_;
    if (auto* a = std::get_if<AnnotationUpdate>(&r); a && a->done) a->done(false, e.what());
    std::lock_guard lock(mu_);
    last_error_ = e.what();
  }
}

}  // namespace testbed::db
