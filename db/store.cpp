#include "db/store.h"

#include <algorithm>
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
    throw DbError("experiment " + std::to_string(experiment) + ": " + e.what());
  }
}

// Experiment time [s] at Unix time `now` of an experiment started at `started`.
double experiment_time(double now, double started, double time_scale, double duration) {
  if (started <= 0) return 0;
  const double t = std::max(0.0, (now - started) * time_scale);
  return duration > 0 ? std::min(t, duration) : t;
}

}  // namespace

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
    return Store(db.release());
  } catch (const DbError& e) {
    throw DbError("open " + path + ": " + e.what());
  }
}

Store::Store(sqlite3* db) : db_(db) {
  try {
    st_ = std::make_unique<Statements>(db);
  } catch (...) {
    sqlite3_close_v2(db_);
    throw;
  }
}

Store::Store(Store&& o) noexcept : db_(std::exchange(o.db_, nullptr)), st_(std::move(o.st_)) {}

Store& Store::operator=(Store&& o) noexcept {
  if (this != &o) {
    st_.reset();
    sqlite3_close_v2(db_);
    db_ = std::exchange(o.db_, nullptr);
    st_ = std::move(o.st_);
  }
  return *this;
}

Store::~Store() {
  st_.reset();  // statements first, then the connection
  sqlite3_close_v2(db_);
}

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
  return SampleCursor(s.release());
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

SampleCursor::SampleCursor(sqlite3_stmt* stmt) : stmt_(stmt) {}

SampleCursor::SampleCursor(SampleCursor&& o) noexcept : stmt_(std::exchange(o.stmt_, nullptr)) {}

SampleCursor& SampleCursor::operator=(SampleCursor&& o) noexcept {
  if (this != &o) {
    sqlite3_finalize(stmt_);
    stmt_ = std::exchange(o.stmt_, nullptr);
  }
  return *this;
}

SampleCursor::~SampleCursor() { sqlite3_finalize(stmt_); }

bool SampleCursor::next(SampleRecord& out) {
  if (!stmt_) return false;
  // Held by s while it steps: at the end, or on an error, s finalizes it.
  Stmt s = Stmt::adopt(std::exchange(stmt_, nullptr), "read samples");
  if (!s.step()) return false;
  read_sample(s, out);
  stmt_ = s.release();
  return true;
}

}  // namespace testbed::db
