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

// Any SQLite failure, with the statement's context and SQLite's message.
class DbError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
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

// Reads samples of one experiment in (agent, t) order without loading them all.
class SampleCursor {
 public:
  SampleCursor(SampleCursor&&) noexcept;
  SampleCursor& operator=(SampleCursor&&) noexcept;
  ~SampleCursor();
  bool next(SampleRecord& out);  // false at the end

 private:
  friend class Store;
  explicit SampleCursor(sqlite3_stmt* stmt);
  sqlite3_stmt* stmt_ = nullptr;
};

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

 private:
  explicit Store(sqlite3* db);
  sqlite3* db_ = nullptr;
  struct Statements;
  std::unique_ptr<Statements> st_;  // prepared once, reused
};

}  // namespace testbed::db
