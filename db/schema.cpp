#include "db/schema.h"

#include <iterator>
#include <string>

#include "db/sqlite_util.h"

namespace testbed::db {

namespace {

// Version 1: the first schema. Frozen: never edit it, add a step instead.
const char* const kV1 = R"sql(
CREATE TABLE experiments (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  name TEXT NOT NULL DEFAULT '',
  kind TEXT NOT NULL CHECK (kind IN ('live', 'offline')),
  status TEXT NOT NULL CHECK (status IN ('created', 'running', 'finished', 'stopped', 'aborted')),
  scenario TEXT NOT NULL DEFAULT '',
  software_version TEXT NOT NULL DEFAULT '',
  git_commit TEXT NOT NULL DEFAULT '',
  created REAL NOT NULL DEFAULT 0,
  started REAL NOT NULL DEFAULT 0,
  ended REAL NOT NULL DEFAULT 0,
  duration REAL NOT NULL DEFAULT 0,
  time_scale REAL NOT NULL DEFAULT 1,
  stop_reason TEXT NOT NULL DEFAULT '',
  notes TEXT NOT NULL DEFAULT '',
  tags TEXT NOT NULL DEFAULT '[]' CHECK (json_valid(tags) AND json_type(tags) = 'array')
);
CREATE TABLE experiment_agents (
  experiment INTEGER NOT NULL REFERENCES experiments (id) ON DELETE CASCADE,
  agent TEXT NOT NULL,
  daemon TEXT NOT NULL DEFAULT '',
  plant TEXT NOT NULL DEFAULT '',
  robot TEXT NOT NULL DEFAULT '',
  params TEXT NOT NULL DEFAULT '{}',
  leader TEXT NOT NULL DEFAULT 'reference',
  lx_off REAL NOT NULL DEFAULT 0,
  ly_off REAL NOT NULL DEFAULT 0,
  ly_comp TEXT NOT NULL DEFAULT 'none',
  gains TEXT NOT NULL DEFAULT '{}',
  PRIMARY KEY (experiment, agent)
);
CREATE TABLE "references" (
  experiment INTEGER NOT NULL REFERENCES experiments (id) ON DELETE CASCADE,
  seq INTEGER NOT NULL,
  t REAL NOT NULL,
  x REAL, y REAL, dx REAL, dy REAL, ddx REAL, ddy REAL, vd REAL, omegad REAL,
  PRIMARY KEY (experiment, seq)
) WITHOUT ROWID;
CREATE TABLE samples (
  experiment INTEGER NOT NULL REFERENCES experiments (id) ON DELETE CASCADE,
  agent TEXT NOT NULL,
  t REAL NOT NULL,
  seq INTEGER NOT NULL,
  x REAL, y REAL, theta REAL, v REAL, omega REAL, ex REAL, ey REAL,
  u1 REAL, u2 REAL, tau_r REAL, tau_l REAL,
  true_x REAL, true_y REAL, true_theta REAL,
  latency REAL
);
CREATE INDEX samples_agent_t ON samples (experiment, agent, t);
CREATE TABLE events (
  id INTEGER PRIMARY KEY,
  experiment INTEGER NOT NULL REFERENCES experiments (id) ON DELETE CASCADE,
  t REAL NOT NULL,
  wall REAL NOT NULL,
  agent TEXT,
  kind TEXT NOT NULL,
  detail TEXT NOT NULL DEFAULT '{}'
);
CREATE INDEX events_experiment_t ON events (experiment, t);
)sql";

// Version 2: the daemon's overrun count and mode per sample, the sample index with seq
// (it then serves ORDER BY agent, t, seq without a sort), and immutability.
const char* const kV2 = R"sql(
ALTER TABLE samples ADD COLUMN overruns INTEGER NOT NULL DEFAULT 0;
ALTER TABLE samples ADD COLUMN mode TEXT NOT NULL DEFAULT 'running';
DROP INDEX samples_agent_t;
CREATE INDEX samples_by_agent_time ON samples (experiment, agent, t, seq);
CREATE TRIGGER experiments_immutable_update
BEFORE UPDATE OF id, name, kind, status, scenario, software_version, git_commit, created, started,
                 ended, duration, time_scale, stop_reason ON experiments
WHEN OLD.status NOT IN ('created', 'running')
BEGIN
  SELECT RAISE(ABORT, 'the experiment is finished: its record is immutable except notes and tags');
END;
CREATE TRIGGER experiments_immutable_delete BEFORE DELETE ON experiments
WHEN OLD.status NOT IN ('created', 'running')
BEGIN SELECT RAISE(ABORT, 'the experiment is finished: its record is immutable'); END;
CREATE TRIGGER experiments_immutable_replace BEFORE INSERT ON experiments
WHEN (SELECT status FROM experiments WHERE id = NEW.id) NOT IN ('created', 'running')
BEGIN SELECT RAISE(ABORT, 'the experiment is finished: its record is immutable'); END;
)sql";

// The child tables' triggers: no INSERT, UPDATE or DELETE of rows of a finished experiment.
// "NOT IN (2 values)" compiles to two comparisons; IN with 3 values would build a temporary
// table on every row (measured: 1.4 µs of a 4.9 µs sample insert).
std::string child_triggers(const std::string& table, const std::string& prefix) {
  const auto ended = [](const char* row) {
    return std::string("(SELECT status FROM experiments WHERE id = ") + row +
           ".experiment) NOT IN ('created', 'running')";
  };
  const std::string raise =
      "BEGIN SELECT RAISE(ABORT, 'the experiment is finished: its record is immutable'); END;\n";
  return "CREATE TRIGGER " + prefix + "_immutable_insert BEFORE INSERT ON " + table + " WHEN " +
         ended("NEW") + "\n" + raise +  //
         "CREATE TRIGGER " + prefix + "_immutable_update BEFORE UPDATE ON " + table + " WHEN " +
         ended("OLD") + " OR " + ended("NEW") + "\n" + raise +  //
         "CREATE TRIGGER " + prefix + "_immutable_delete BEFORE DELETE ON " + table + " WHEN " +
         ended("OLD") + "\n" + raise;
}

void apply_v1(sqlite3* db) { exec(db, kV1, "create schema v1"); }

void apply_v2(sqlite3* db) {
  exec(db, kV2, "migrate to v2");
  const std::string triggers =
      child_triggers("samples", "samples") + child_triggers("\"references\"", "references") +
      child_triggers("events", "events") + child_triggers("experiment_agents", "experiment_agents");
  exec(db, triggers.c_str(), "migrate to v2: triggers");
}

struct Step {
  int from;
  void (*apply)(sqlite3*);
};
constexpr Step kSteps[] = {{0, apply_v1}, {1, apply_v2}};
static_assert(std::size(kSteps) == kSchemaVersion, "one step per schema version");

void set_user_version(sqlite3* db, int v) {
  // PRAGMA takes no parameters; v is one of our own constants.
  const std::string sql = "PRAGMA user_version = " + std::to_string(v);
  exec(db, sql.c_str(), "set user_version");
}

// What a database holds, read in one statement: one consistent snapshot, even while
// another process migrates it.
struct Contents {
  int version = 0;      // user_version
  std::string objects;  // its tables, indexes, triggers, views by name ("" when none)
  int testbed_tables = 0;
};

Contents contents(sqlite3* db) {
  Stmt s(db,
         "SELECT (SELECT user_version FROM pragma_user_version), "
         "(SELECT group_concat(name, ', ') FROM (SELECT name FROM sqlite_master "
         "WHERE name NOT LIKE 'sqlite!_%' ESCAPE '!' ORDER BY name)), "
         "(SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name IN "
         "('experiments', 'experiment_agents', 'references', 'samples', 'events'))",
         "read schema");
  s.step();
  return {static_cast<int>(s.int64(0)), s.text(1), static_cast<int>(s.int64(2))};
}

void check_migratable(const Contents& c) {
  if (c.version > kSchemaVersion)
    throw DbError("schema version " + std::to_string(c.version) + " is newer than this build's " +
                  std::to_string(kSchemaVersion) +
                  ": the file was written by a newer testbed; open it with that version or later");
  if (c.version == 0 && !c.objects.empty())
    throw DbError("not a testbed store: user_version 0 but it has tables of its own (" + c.objects +
                  ")");
}

void run_step(sqlite3* db, const Step& step) {
  Transaction tx(db);
  // Re-read under the write lock: another process may have migrated meanwhile.
  const Contents c = contents(db);
  if (c.version == step.from) {
    check_migratable(c);
    step.apply(db);
    set_user_version(db, step.from + 1);
  }
  tx.commit();
}

}  // namespace

int user_version(sqlite3* db) {
  Stmt s(db, "PRAGMA user_version", "read user_version");
  s.step();
  return static_cast<int>(s.int64(0));
}

void create_v1(sqlite3* db) {
  Transaction tx(db);
  const Contents c = contents(db);
  if (c.version != 0 || !c.objects.empty())
    throw DbError("create schema v1: the database is not empty");
  apply_v1(db);
  set_user_version(db, 1);
  tx.commit();
}

void check_migratable(sqlite3* db) { check_migratable(contents(db)); }

void migrate(sqlite3* db) {
  check_migratable(db);
  for (const Step& step : kSteps)
    if (user_version(db) == step.from) run_step(db, step);
  check_current(db);
}

void check_current(sqlite3* db) {
  const Contents c = contents(db);
  check_migratable(c);
  if (c.version == 0) throw DbError("no testbed store here (an empty database)");
  if (c.version < kSchemaVersion)
    throw DbError("schema version " + std::to_string(c.version) + " is older than this build's " +
                  std::to_string(kSchemaVersion) +
                  ": run a current testbed-server or testbed-db on it once to migrate");
  if (c.testbed_tables != 5)
    throw DbError("not a testbed store: user_version " + std::to_string(c.version) +
                  " but the testbed tables are missing");
}

}  // namespace testbed::db
