// The experiment store: every experiment the testbed runs, live or offline, as a
// complete record in SQLite (schema in docs/database.md). A Store is one connection:
// use one per thread. Writes of a running experiment go through db::Writer, never
// directly from the network thread.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

struct sqlite3;
struct sqlite3_stmt;

namespace testbed::db {

// Any SQLite failure, with the statement's context and SQLite's message, and SQLite's
// extended result code (0 for a refusal of the store's own, e.g. "no experiment 7").
class DbError : public std::runtime_error {
 public:
  explicit DbError(const std::string& what, int code = 0) : std::runtime_error(what), code_(code) {}
  int code() const { return code_; }
  // The store itself failed (disk full, I/O error, file gone or unwritable, ...), as
  // opposed to one record it refused (a constraint, the immutability trigger): what was
  // being written in that transaction is lost unless written again.
  bool store_failed() const;
  bool disk_full() const;  // SQLITE_FULL: the disk (or max_page_count) is full

 private:
  int code_ = 0;
};

inline constexpr int kSchemaVersion = 2;  // PRAGMA user_version of a current store

struct ExperimentRecord {
  std::int64_t id = 0;
  std::string name;
  std::string kind = "live";         // "live" | "offline"
  std::string status = "created";    // created | running | finished | stopped | aborted
  std::string scenario;              // the scenario JSON as given
  std::string software_version, git_commit;
  double created = 0, started = 0, ended = 0;  // Unix time [s]; 0 = not (yet)
  double duration = 0;               // the scenario's duration [s]
  double time_scale = 1;
  std::string stop_reason;
  std::string notes;
  std::vector<std::string> tags;
};

struct AgentRecord {
  std::int64_t experiment = 0;
  std::string agent;    // agent id in the scenario
  std::string daemon;   // daemon name that played it ("" offline)
  std::string plant;    // "sim" | "hardware" | "offline"
  std::string robot;    // robot name in the scenario
  std::string params;   // JSON: {"m", "J", "eta", "gamma", "l", "r", "max_torque"}
  std::string leader;   // "reference" or an agent id
  double lx_off = 0, ly_off = 0;
  std::string ly_comp;  // none | exact | smooth
  std::string gains;    // JSON: {"Ke", "Kz", "L"}
};

struct ReferenceRecord {
  std::int64_t experiment = 0;
  std::int64_t seq = 0;  // datagram sequence number (offline: tick index)
  double t = 0;          // experiment time [s]
  double x = 0, y = 0, dx = 0, dy = 0, ddx = 0, ddy = 0;  // pd, ṗd, p̈d
  double vd = 0, omegad = 0;
};

struct SampleRecord {
  std::int64_t experiment = 0;
  std::string agent;
  double t = 0;            // the agent's experiment time [s]
  std::int64_t seq = 0;    // STATE datagram sequence number (offline: tick index)
  double x = 0, y = 0, theta = 0;  // pose the controller used
  double v = 0, omega = 0;
  double ex = 0, ey = 0;
  double u1 = 0, u2 = 0, tau_r = 0, tau_l = 0;
  std::optional<double> true_x, true_y, true_theta;  // simulated plants
  std::optional<double> latency;  // age of the input the controller used [s]; offline: none
  std::int64_t overruns = 0;      // control overruns so far (cumulative)
  std::string mode = "running";   // the daemon's mode (protocol::Mode name)
};

struct EventRecord {
  std::int64_t id = 0;        // assigned by the store
  std::int64_t experiment = 0;
  double t = 0;               // experiment time [s]
  double wall = 0;            // Unix time [s]
  std::optional<std::string> agent;
  std::string kind;           // joined, lost, recovered, stopped, estop, overruns, dropped, ...
  std::string detail = "{}";  // JSON object
};

struct SampleFilter {
  std::optional<std::string> agent;
  std::optional<double> from, to;  // experiment time range, inclusive
};

class Store;

// Reads samples of one experiment in (agent, t, seq) order without loading them all: in
// pages of kPageRows rows, each read in its own short read transaction (unless the caller
// holds one open), so a reader that stops half-way (a stalled download) holds no snapshot
// and never keeps the writer's WAL from being checkpointed. The pages of an experiment
// still being written may see rows committed after the first page (never a row twice).
class SampleCursor {
 public:
  static constexpr int kPageRows = 512;
  SampleCursor(SampleCursor&&) noexcept;
  SampleCursor& operator=(SampleCursor&&) noexcept;
  ~SampleCursor();
  bool next(SampleRecord& out);  // false at the end

 private:
  friend class Store;
  SampleCursor(sqlite3_stmt* stmt, bool one_agent);
  bool read_page();
  sqlite3_stmt* stmt_ = nullptr;  // reset between pages; the connection lives while it does
  bool one_agent_ = false, end_ = false;
  std::vector<SampleRecord> page_;
  std::vector<std::int64_t> rowids_;
  std::size_t at_ = 0;
  // The last row read (its agent, t, seq, rowid): the next page starts after it.
  std::string last_agent_;
  double last_t_ = 0;
  std::int64_t last_seq_ = 0, last_rowid_ = 0;
  bool any_ = false;
};

// Which file a path names: its device and inode, or none.
struct FileId {
  bool exists = false;
  std::uint64_t dev = 0, ino = 0;
  bool operator==(const FileId&) const = default;
};
FileId file_id(const std::string& path);

// The store's three files: the database, its -wal and its -shm.
struct StoreFiles {
  FileId db, wal, shm;
};
StoreFiles store_files(const std::string& path);

// Which of the files a connection opened (`opened`) the path no longer names (`now`):
// deleted or replaced by another file. "" when nothing changed; a file not there at open
// is not watched. `name` is the database's path, for the message.
std::string files_changed(const StoreFiles& opened, const StoreFiles& now, const std::string& name);

class Store {
 public:
  enum class Mode { kReadWrite, kReadOnly };
  // Opens (creating and migrating in kReadWrite) the store at `path` (":memory:" for
  // tests). WAL mode, synchronous=NORMAL, foreign keys on, busy timeout 5 s.
  // Throws DbError: unreadable file, not a testbed store, a newer schema than this build.
  static Store open(const std::string& path, Mode mode = Mode::kReadWrite);
  Store(Store&&) noexcept;
  Store& operator=(Store&&) noexcept;
  ~Store();

  int schema_version() const;
  std::int64_t max_experiment_id() const;

  // Transactions (the writer batches with them).
  void begin();
  void commit();
  void rollback();

  // Writes. A finished experiment (finished, stopped, aborted) is immutable except its
  // notes and tags: the database itself refuses other changes (triggers) with DbError.
  void insert_experiment(const ExperimentRecord& e);  // e.id must be set (> 0)
  // Inserts with a new id (one above every id ever used) and returns it.
  std::int64_t create_experiment(const ExperimentRecord& e);
  void insert_agent(const AgentRecord& a);
  // started / ended of 0 leave those columns as they are.
  void update_status(std::int64_t id, const std::string& status, double started, double ended,
                     const std::string& stop_reason);
  void insert_reference(const ReferenceRecord& r);
  void insert_sample(const SampleRecord& s);
  std::int64_t insert_event(const EventRecord& e);
  bool set_notes(std::int64_t id, const std::string& notes);      // false: no such experiment
  bool set_tags(std::int64_t id, const std::vector<std::string>& tags);
  bool add_tag(std::int64_t id, const std::string& tag);          // idempotent
  // At server start: experiments left created/running by a server that died become
  // aborted (ended = now), with an `aborted` event. Returns how many.
  int mark_unfinished_aborted(double now_unix);

  // Reads.
  std::optional<ExperimentRecord> experiment(std::int64_t id) const;
  // Newest first.
  std::vector<ExperimentRecord> experiments(int limit, int offset) const;
  std::int64_t count_experiments() const;
  std::vector<AgentRecord> agents(std::int64_t experiment) const;
  std::vector<EventRecord> events(std::int64_t experiment) const;
  std::vector<ReferenceRecord> references(std::int64_t experiment) const;
  SampleCursor samples(std::int64_t experiment, const SampleFilter& f = {}) const;
  std::int64_t count_samples(std::int64_t experiment, const std::optional<std::string>& agent = {}) const;

  sqlite3* handle() const { return db_; }  // for the migration tests and tools

  // The file this connection has open, and whether its path still names it. A store file
  // deleted or replaced under a running server (docs/database.md, "Faults") is re-created
  // by the writer (Writer; recreate_at); other connections then follow it (follow_file).
  const std::string& path() const { return path_; }
  const StoreFiles& opened_files() const { return opened_; }
  // Writes a complete copy of what this connection sees (VACUUM INTO) to `path` and puts
  // it in place of whatever is there, with no stale -wal or -shm beside it. Throws DbError.
  void recreate_at(const std::string& path);
  // If the path now names another store file than the one open (re-created), opens that
  // one instead, in the same mode, and returns true. Throws DbError if that fails.
  bool follow_file();

 private:
  explicit Store(sqlite3* db);
  void close();  // never deletes, by name, a -wal or -shm that may be another file's now
  sqlite3* db_ = nullptr;
  std::string path_;
  Mode mode_ = Mode::kReadWrite;
  StoreFiles opened_;
  struct Statements;
  std::unique_ptr<Statements> st_;  // prepared once, reused
};

}  // namespace testbed::db
