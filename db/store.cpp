#include "db/store.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <tuple>
#include <utility>

#include "db/schema.h"
#include "db/store_statements.h"

namespace testbed::db {

namespace {

constexpr int kBusyTimeoutMs = 5000;

// The first read of a file that is not SQLite fails with SQLITE_NOTADB: say so plainly.
void probe(sqlite3* db) {
  const int rc = sqlite3_exec(db, "SELECT count(*) FROM sqlite_master", nullptr, nullptr, nullptr);
  if ((rc & 0xff) == SQLITE_NOTADB)
    throw DbError("not an SQLite database (" + std::string(sqlite3_errmsg(db)) + ")");
  if (rc != SQLITE_OK) fail(db, "read schema");
}

// Switching a new file to WAL needs a moment alone with it, and SQLite does not wait for
// that through the busy handler: wait here, as long as the busy timeout.
void use_wal(sqlite3* db) {
  for (int waited_ms = 0;; waited_ms += 10) {
    const int rc = sqlite3_exec(db, "PRAGMA journal_mode = WAL", nullptr, nullptr, nullptr);
    if (rc == SQLITE_OK) return;  // ":memory:" stays "memory": fine
    if ((rc & 0xff) != SQLITE_BUSY || waited_ms >= kBusyTimeoutMs) fail(db, "set journal_mode");
    sqlite3_sleep(10);
  }
}

// Child-table writes name the experiment in their errors (the trigger's text cannot).
void run_for(Stmt& s, std::int64_t experiment) {
  try {
    s.run();
  } catch (const DbError& e) {
    throw DbError("experiment " + std::to_string(experiment) + ": " + e.what(), e.code());
  }
}

// Experiment time [s] at Unix time `now` of an experiment started at `started`.
double experiment_time(double now, double started, double time_scale, double duration) {
  if (started <= 0) return 0;
  const double t = std::max(0.0, (now - started) * time_scale);
  return duration > 0 ? std::min(t, duration) : t;
}

// Tells SQLite not to delete the -wal and -shm by name when this connection closes
// (SQLITE_FCNTL_PERSIST_WAL): once the path names another file, those names may be the
// new store's.
void keep_wal_files(sqlite3* db) {
  int on = 1;
  sqlite3_file_control(db, "main", SQLITE_FCNTL_PERSIST_WAL, &on);
}

}  // namespace

bool DbError::store_failed() const {
  switch (code_ & 0xff) {
    case SQLITE_FULL: case SQLITE_IOERR: case SQLITE_CANTOPEN: case SQLITE_READONLY:
    case SQLITE_CORRUPT: case SQLITE_NOTADB: case SQLITE_NOMEM: case SQLITE_BUSY:
    case SQLITE_LOCKED: case SQLITE_PROTOCOL: case SQLITE_PERM: case SQLITE_ABORT:
    case SQLITE_NOLFS: case SQLITE_INTERRUPT:
      return true;
    default:
      return false;
  }
}

bool DbError::disk_full() const { return (code_ & 0xff) == SQLITE_FULL; }

// ------------------------------------------------------------------------- files

FileId file_id(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return {};
  return {true, static_cast<std::uint64_t>(st.st_dev), static_cast<std::uint64_t>(st.st_ino)};
}

StoreFiles store_files(const std::string& path) {
  return {file_id(path), file_id(path + "-wal"), file_id(path + "-shm")};
}

std::string files_changed(const StoreFiles& opened, const StoreFiles& now, const std::string& name) {
  std::string out;
  const std::tuple<const FileId&, const FileId&, const char*> files[] = {
      {opened.db, now.db, ""}, {opened.wal, now.wal, "-wal"}, {opened.shm, now.shm, "-shm"}};
  for (const auto& [was, is, suffix] : files) {
    if (!was.exists || was == is) continue;
    out += (out.empty() ? "" : ", ") + name + suffix + (is.exists ? " was replaced" : " was deleted");
  }
  return out;
}

// ------------------------------------------------------------------------- lifecycle

Store Store::open(const std::string& path, Mode mode) {
  const bool read_only = mode == Mode::kReadOnly;
  // NOMUTEX: a Store is one thread's connection, so SQLite need not lock around each call
  // (24 calls per sample insert).
  DbHandle db =
      open_db(path, SQLITE_OPEN_NOMUTEX | (read_only ? SQLITE_OPEN_READONLY
                                                     : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE));
  try {
    sqlite3_busy_timeout(db.get(), kBusyTimeoutMs);
    probe(db.get());
    if (read_only) {
      exec(db.get(), "PRAGMA foreign_keys = ON", "set foreign_keys");
      check_current(db.get());
    } else {
      check_migratable(db.get());  // before WAL: a foreign file is left as it was
      use_wal(db.get());
      exec(db.get(),
           "PRAGMA synchronous = NORMAL; PRAGMA foreign_keys = ON; PRAGMA recursive_triggers = ON",
           "set pragmas");
      migrate(db.get());
    }
    Store store(db.release());
    store.path_ = path;
    store.mode_ = mode;
    store.opened_ = store_files(path);
    return store;
  } catch (const DbError& e) {
    throw DbError("open " + path + ": " + e.what(), e.code());
  }
}

void Store::close() {
  st_.reset();  // statements first, then the connection
  if (db_ && !path_.empty() && !files_changed(opened_, store_files(path_), path_).empty())
    keep_wal_files(db_);
  sqlite3_close_v2(db_);
  db_ = nullptr;
}

void Store::recreate_at(const std::string& target) {
  const std::string tmp = target + ".recovering";
  std::remove(tmp.c_str());
  {
    Stmt v(db_, "VACUUM INTO ?1", "re-create " + target);
    v.bind(1, std::string_view(tmp));
    try {
      v.run();
    } catch (const DbError&) {
      std::remove(tmp.c_str());
      throw;
    }
  }
  keep_wal_files(db_);
  // The -wal and -shm at the path are this connection's (or gone): a new connection must
  // not find them beside the new file, so they go first.
  for (const char* suffix : {"-wal", "-shm"}) std::remove((target + suffix).c_str());
  if (std::rename(tmp.c_str(), target.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp.c_str());
    throw DbError("re-create " + target + ": rename: " + std::strerror(err), SQLITE_CANTOPEN);
  }
}

bool Store::follow_file() {
  if (path_.empty()) return false;
  const FileId now = file_id(path_);
  if (!opened_.db.exists || !now.exists || now == opened_.db) return false;
  *this = open(path_, mode_);
  return true;
}

Store::Store(sqlite3* db) : db_(db) {
  try {
    st_ = std::make_unique<Statements>(db);
  } catch (...) {
    sqlite3_close_v2(db_);
    throw;
  }
}

Store::Store(Store&& o) noexcept
    : db_(std::exchange(o.db_, nullptr)),
      path_(std::move(o.path_)),
      mode_(o.mode_),
      opened_(o.opened_),
      st_(std::move(o.st_)) {}

Store& Store::operator=(Store&& o) noexcept {
  if (this != &o) {
    close();
    db_ = std::exchange(o.db_, nullptr);
    path_ = std::move(o.path_);
    mode_ = o.mode_;
    opened_ = o.opened_;
    st_ = std::move(o.st_);
  }
  return *this;
}

Store::~Store() { close(); }

int Store::schema_version() const {
  Stmt& s = st_->user_version;
  auto scope = s.scope();
  s.step();
  return static_cast<int>(s.int64(0));
}

std::int64_t Store::max_experiment_id() const {
  Stmt& s = st_->max_experiment_id;
  auto scope = s.scope();
  s.step();
  return s.int64(0);
}

void Store::begin() { st_->begin.run(); }
void Store::commit() { st_->commit.run(); }
void Store::rollback() { st_->rollback.run(); }

// ---------------------------------------------------------------------------- writes

namespace {

// ?1 is the id: NULL lets SQLite choose one above every id ever used (AUTOINCREMENT).
void bind_experiment(Stmt& s, const ExperimentRecord& e, const std::string& tags) {
  s.bind(2, e.name).bind(3, e.kind).bind(4, e.status).bind(5, e.scenario);
  s.bind(6, e.software_version).bind(7, e.git_commit).bind(8, e.created).bind(9, e.started);
  s.bind(10, e.ended).bind(11, e.duration).bind(12, e.time_scale).bind(13, e.stop_reason);
  s.bind(14, e.notes).bind(15, tags);
}

}  // namespace

void Store::insert_experiment(const ExperimentRecord& e) {
  if (e.id <= 0) throw DbError("insert experiment: id must be > 0, not " + std::to_string(e.id));
  const std::string tags = st_->tags_json(e.tags);
  Stmt& s = st_->insert_experiment;
  s.bind(1, e.id);
  bind_experiment(s, e, tags);
  run_for(s, e.id);
}

std::int64_t Store::create_experiment(const ExperimentRecord& e) {
  follow_file();  // the writer re-created the file: create the experiment in the new one
  if (opened_.db.exists && !file_id(path_).exists)
    throw DbError(path_ + " was deleted; the writer re-creates it from its open connection within a second: try again",
                  SQLITE_CANTOPEN);
  const std::string tags = st_->tags_json(e.tags);
  Stmt& s = st_->insert_experiment;
  s.bind_null(1);
  bind_experiment(s, e, tags);
  s.run();
  return sqlite3_last_insert_rowid(db_);
}

void Store::insert_agent(const AgentRecord& a) {
  Stmt& s = st_->insert_agent;
  s.bind(1, a.experiment).bind(2, a.agent).bind(3, a.daemon).bind(4, a.plant).bind(5, a.robot);
  s.bind(6, a.params).bind(7, a.leader).bind(8, a.lx_off).bind(9, a.ly_off).bind(10, a.ly_comp);
  s.bind(11, a.gains);
  run_for(s, a.experiment);
}

void Store::update_status(std::int64_t id, const std::string& status, double started, double ended,
                          const std::string& stop_reason) {
  Stmt& s = st_->update_status;
  s.bind(1, id).bind(2, status).bind(3, started).bind(4, ended).bind(5, stop_reason);
  run_for(s, id);
  if (sqlite3_changes(db_) == 0)
    throw DbError("update status: no experiment " + std::to_string(id));
}

void Store::insert_reference(const ReferenceRecord& r) {
  Stmt& s = st_->insert_reference;
  s.bind(1, r.experiment).bind(2, r.seq).bind(3, r.t).bind(4, r.x).bind(5, r.y).bind(6, r.dx);
  s.bind(7, r.dy).bind(8, r.ddx).bind(9, r.ddy).bind(10, r.vd).bind(11, r.omegad);
  run_for(s, r.experiment);
}

void Store::insert_sample(const SampleRecord& r) {
  Stmt& s = st_->insert_sample;
  s.bind(1, r.experiment).bind(2, r.agent).bind(3, r.t).bind(4, r.seq).bind(5, r.x).bind(6, r.y);
  s.bind(7, r.theta).bind(8, r.v).bind(9, r.omega).bind(10, r.ex).bind(11, r.ey).bind(12, r.u1);
  s.bind(13, r.u2).bind(14, r.tau_r).bind(15, r.tau_l).bind_opt(16, r.true_x);
  s.bind_opt(17, r.true_y).bind_opt(18, r.true_theta).bind_opt(19, r.latency);
  s.bind(20, r.overruns).bind(21, r.mode);
  run_for(s, r.experiment);
}

std::int64_t Store::insert_event(const EventRecord& e) {
  Stmt& s = st_->insert_event;
  s.bind(1, e.experiment).bind(2, e.t).bind(3, e.wall).bind_opt(4, e.agent).bind(5, e.kind);
  s.bind(6, e.detail);
  run_for(s, e.experiment);
  return sqlite3_last_insert_rowid(db_);
}

bool Store::set_notes(std::int64_t id, const std::string& notes) {
  Stmt& s = st_->set_notes;
  s.bind(1, id).bind(2, notes);
  run_for(s, id);
  return sqlite3_changes(db_) > 0;
}

bool Store::set_tags(std::int64_t id, const std::vector<std::string>& tags) {
  const std::string json = st_->tags_json(tags);
  Stmt& s = st_->set_tags;
  s.bind(1, id).bind(2, json);
  run_for(s, id);
  return sqlite3_changes(db_) > 0;
}

bool Store::add_tag(std::int64_t id, const std::string& tag) {
  Stmt& s = st_->add_tag;  // appends unless the tag is there already
  s.bind(1, id).bind(2, tag);
  run_for(s, id);
  if (sqlite3_changes(db_) > 0) return true;
  Stmt& e = st_->experiment_exists;
  auto scope = e.scope();
  e.bind(1, id);
  return e.step();
}

int Store::mark_unfinished_aborted(double now_unix) {
  Savepoint sp(db_);  // nests in the caller's transaction, if any
  std::vector<std::tuple<std::int64_t, std::string, double>> unfinished;  // id, status, t
  {
    Stmt& s = st_->unfinished;
    auto scope = s.scope();
    while (s.step())
      unfinished.emplace_back(s.int64(0), s.text(1),
                              experiment_time(now_unix, s.real(2), s.real(3), s.real(4)));
  }
  const std::string reason = "left unfinished by a server that exited";
  for (const auto& [id, status, t] : unfinished) {
    EventRecord ev;  // first, while the experiment still accepts events
    ev.experiment = id;
    ev.t = t;
    ev.wall = now_unix;
    ev.kind = "aborted";
    ev.detail = "{\"previous_status\":\"" + status + "\",\"reason\":\"" + reason + "\"}";
    insert_event(ev);
    Stmt& s = st_->abort;
    s.bind(1, id).bind(2, now_unix).bind(3, reason);
    run_for(s, id);
  }
  sp.release();
  return static_cast<int>(unfinished.size());
}

// ----------------------------------------------------------------------------- reads

std::optional<ExperimentRecord> Store::experiment(std::int64_t id) const {
  Stmt& s = st_->experiment;
  auto scope = s.scope();
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return st_->read_experiment(s);
}

std::vector<ExperimentRecord> Store::experiments(int limit, int offset) const {
  Stmt& s = st_->experiments;
  auto scope = s.scope();
  s.bind(1, limit).bind(2, std::max(offset, 0));
  std::vector<ExperimentRecord> out;
  while (s.step()) out.push_back(st_->read_experiment(s));
  return out;
}

std::int64_t Store::count_experiments() const {
  Stmt& s = st_->count_experiments;
  auto scope = s.scope();
  s.step();
  return s.int64(0);
}

std::vector<AgentRecord> Store::agents(std::int64_t experiment) const {
  Stmt& s = st_->agents;
  auto scope = s.scope();
  s.bind(1, experiment);
  std::vector<AgentRecord> out;
  while (s.step()) {
    AgentRecord& a = out.emplace_back();
    a.experiment = s.int64(0);
    a.agent = s.text(1);
    a.daemon = s.text(2);
    a.plant = s.text(3);
    a.robot = s.text(4);
    a.params = s.text(5);
    a.leader = s.text(6);
    a.lx_off = s.real(7);
    a.ly_off = s.real(8);
    a.ly_comp = s.text(9);
    a.gains = s.text(10);
  }
  return out;
}

std::vector<EventRecord> Store::events(std::int64_t experiment) const {
  Stmt& s = st_->events;
  auto scope = s.scope();
  s.bind(1, experiment);
  std::vector<EventRecord> out;
  while (s.step()) {
    EventRecord& e = out.emplace_back();
    e.id = s.int64(0);
    e.experiment = s.int64(1);
    e.t = s.real(2);
    e.wall = s.real(3);
    e.agent = s.opt_text(4);
    e.kind = s.text(5);
    e.detail = s.text(6);
  }
  return out;
}

std::vector<ReferenceRecord> Store::references(std::int64_t experiment) const {
  Stmt& s = st_->references;
  auto scope = s.scope();
  s.bind(1, experiment);
  std::vector<ReferenceRecord> out;
  while (s.step()) {
    ReferenceRecord& r = out.emplace_back();
    r.experiment = s.int64(0);
    r.seq = s.int64(1);
    r.t = s.real(2);
    double* const values[] = {&r.x, &r.y, &r.dx, &r.dy, &r.ddx, &r.ddy, &r.vd, &r.omegad};
    int col = 3;
    for (double* v : values) *v = s.real_or_nan(col++);
  }
  return out;
}

SampleCursor Store::samples(std::int64_t experiment, const SampleFilter& f) const {
  // Its own statement, so that several cursors can be open at once; copies of the
  // bound text, since the filter may not outlive the cursor.
  Stmt s(db_, samples_query(f.agent.has_value()), "read samples");
  s.bind(1, experiment);
  if (f.agent) s.bind_copy(2, *f.agent);
  const double inf = std::numeric_limits<double>::infinity();
  s.bind(3, f.from.value_or(-inf)).bind(4, f.to.value_or(inf));
  return SampleCursor(s.release(), f.agent.has_value());
}

std::int64_t Store::count_samples(std::int64_t experiment,
                                  const std::optional<std::string>& agent) const {
  Stmt& s = agent ? st_->count_agent_samples : st_->count_samples;
  auto scope = s.scope();
  s.bind(1, experiment);
  if (agent) s.bind(2, *agent);
  s.step();
  return s.int64(0);
}

// ---------------------------------------------------------------------------- cursor

SampleCursor::SampleCursor(sqlite3_stmt* stmt, bool one_agent) : stmt_(stmt), one_agent_(one_agent) {}

SampleCursor::SampleCursor(SampleCursor&& o) noexcept
    : stmt_(std::exchange(o.stmt_, nullptr)),
      one_agent_(o.one_agent_),
      end_(o.end_),
      page_(std::move(o.page_)),
      rowids_(std::move(o.rowids_)),
      at_(o.at_),
      last_agent_(std::move(o.last_agent_)),
      last_t_(o.last_t_),
      last_seq_(o.last_seq_),
      last_rowid_(o.last_rowid_),
      any_(o.any_) {}

SampleCursor& SampleCursor::operator=(SampleCursor&& o) noexcept {
  if (this != &o) {
    sqlite3_finalize(stmt_);
    stmt_ = std::exchange(o.stmt_, nullptr);
    one_agent_ = o.one_agent_;
    end_ = o.end_;
    page_ = std::move(o.page_);
    rowids_ = std::move(o.rowids_);
    at_ = o.at_;
    last_agent_ = std::move(o.last_agent_);
    last_t_ = o.last_t_;
    last_seq_ = o.last_seq_;
    last_rowid_ = o.last_rowid_;
    any_ = o.any_;
  }
  return *this;
}

SampleCursor::~SampleCursor() { sqlite3_finalize(stmt_); }

// One page, read to its end and reset at once: the statement holds no read transaction
// between pages.
bool SampleCursor::read_page() {
  page_.clear();
  rowids_.clear();
  at_ = 0;
  if (!stmt_ || end_) return false;
  // Held by s while it steps: on an error, s finalizes it (the cursor is then at its end).
  Stmt s = Stmt::adopt(std::exchange(stmt_, nullptr), "read samples");
  const double inf = std::numeric_limits<double>::infinity();
  const std::int64_t min = std::numeric_limits<std::int64_t>::min();
  if (!one_agent_) s.bind_copy(5, any_ ? std::string_view(last_agent_) : std::string_view());
  s.bind(6, any_ ? last_t_ : -inf).bind(7, any_ ? last_seq_ : min).bind(8, any_ ? last_rowid_ : min);
  s.bind(9, SampleCursor::kPageRows);
  while (s.step()) {
    read_sample(s, page_.emplace_back());
    rowids_.push_back(s.int64(21));
  }
  sqlite3_reset(s.get());  // ends the read; the bindings of ?1..?4 stay
  stmt_ = s.release();
  if (page_.size() < static_cast<std::size_t>(kPageRows)) end_ = true;
  if (!page_.empty()) {
    const SampleRecord& last = page_.back();
    last_agent_ = last.agent;
    last_t_ = last.t;
    last_seq_ = last.seq;
    last_rowid_ = rowids_.back();
    any_ = true;
  }
  return !page_.empty();
}

bool SampleCursor::next(SampleRecord& out) {
  if (at_ >= page_.size() && !read_page()) return false;
  out = std::move(page_[at_++]);
  return true;
}

}  // namespace testbed::db
