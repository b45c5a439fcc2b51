// Schema migrations: a version-1 store with data becomes a current one on open, intact.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "db/schema.h"
#include "db/sqlite_util.h"
#include "db/store.h"
#include "tests/db/store_test_util.h"

namespace testbed::db {
namespace {

using test::experiment_record;
using test::sample_record;
using test::TempStore;

std::vector<std::string> column(sqlite3* db, const char* sql) {
  Stmt q(db, sql, "q");
  std::vector<std::string> out;
  while (q.step()) out.push_back(q.text(0));
  return out;
}

// Every object's SQL, by name: what "the schema" is.
std::vector<std::string> schema_of(sqlite3* db) {
  return column(db,
                "SELECT type || ' ' || name || ': ' || coalesce(sql, '') FROM sqlite_master "
                "WHERE name NOT LIKE 'sqlite_%' ORDER BY name");
}

// A version-1 store as a testbed of that version left it: experiment 1 finished,
// experiment 2 running, rows in every table. Written with raw, prepared SQL.
void write_v1_store(const std::string& path) {
  DbHandle db = open_db(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
  create_v1(db.get());
  ASSERT_EQ(user_version(db.get()), 1);
  Transaction tx(db.get());
  Stmt e(db.get(),
         "INSERT INTO experiments (id, name, kind, status, scenario, created, started, ended, "
         "duration, stop_reason, tags) VALUES (?1, ?2, 'live', ?3, '{}', 100, 101, ?4, 60, ?5, ?6)",
         "experiment");
  e.bind(1, 1).bind(2, std::string_view("old run")).bind(3, std::string_view("finished"));
  e.bind(4, 161.0).bind(5, std::string_view("duration reached"));
  e.bind(6, std::string_view(R"(["v1", "ünï"])"));
  e.run();
  e.bind(1, 2).bind(2, std::string_view("interrupted")).bind(3, std::string_view("running"));
  e.bind(4, 0.0).bind(5, std::string_view("")).bind(6, std::string_view("[]"));
  e.run();
  Stmt s(db.get(),
         "INSERT INTO samples (experiment, agent, t, seq, x, y, theta, v, omega, ex, ey, u1, u2, "
         "tau_r, tau_l, true_x, latency) VALUES (?1, 'a', ?2, ?3, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, "
         "11, ?4, 0.004)",
         "sample");
  for (int i = 0; i < 20; ++i) {
    s.bind(1, 1 + i % 2).bind(2, 0.1 * i).bind(3, i);
    if (i % 2) s.bind(4, 1.5);
    s.run();
  }
  exec(db.get(),
       "INSERT INTO experiment_agents (experiment, agent, daemon, plant, robot, leader) "
       "VALUES (1, 'a', 'd1', 'sim', 'agent1', 'reference');"
       "INSERT INTO \"references\" (experiment, seq, t, x, y) VALUES (1, 0, 0, 1, 2), (1, 1, 0.1, "
       "3, 4);"
       "INSERT INTO events (experiment, t, wall, agent, kind, detail) "
       "VALUES (1, 0, 100, NULL, 'joined', '{}'), (1, 60, 161, 'a', 'finished', '{}')",
       "rows");
  tx.commit();
}

TEST(MigrationTest, V1StoreBecomesCurrentWithItsDataIntact) {
  TempStore f;
  write_v1_store(f.path());
  Store s = Store::open(f.path());
  EXPECT_EQ(s.schema_version(), kSchemaVersion);
  EXPECT_EQ(user_version(s.handle()), 2);

  const auto e1 = *s.experiment(1);
  EXPECT_EQ(e1.name, "old run");
  EXPECT_EQ(e1.status, "finished");
  EXPECT_EQ(e1.ended, 161);
  EXPECT_EQ(e1.stop_reason, "duration reached");
  EXPECT_EQ(e1.tags, (std::vector<std::string>{"v1", "ünï"}));
  EXPECT_EQ(s.experiment(2)->status, "running");
  EXPECT_EQ(s.agents(1).size(), 1u);
  EXPECT_EQ(s.references(1).size(), 2u);
  EXPECT_EQ(s.references(1)[1].y, 4);
  ASSERT_EQ(s.events(1).size(), 2u);
  EXPECT_FALSE(s.events(1)[0].agent.has_value());

  EXPECT_EQ(s.count_samples(1), 10);
  const auto rows = test::read_all(s, 2);
  ASSERT_EQ(rows.size(), 10u);
  for (const auto& r : rows) {
    EXPECT_EQ(r.overruns, 0);  // the new columns' defaults
    EXPECT_EQ(r.mode, "running");
    EXPECT_EQ(r.tau_l, 11);
    EXPECT_EQ(r.true_x, 1.5);
    EXPECT_FALSE(r.true_y.has_value());
  }
  for (std::size_t i = 1; i < rows.size(); ++i) EXPECT_LT(rows[i - 1].t, rows[i].t);
}

TEST(MigrationTest, MigratedStoreEnforcesImmutability) {
  TempStore f;
  write_v1_store(f.path());
  Store s = Store::open(f.path());
  const auto triggers = column(s.handle(), "SELECT name FROM sqlite_master WHERE type = 'trigger'");
  EXPECT_EQ(triggers.size(), 15u);  // 3 on experiments, 3 on each of 4 child tables
  const auto indexes = column(
      s.handle(), "SELECT name FROM sqlite_master WHERE type = 'index' AND tbl_name = 'samples'");
  EXPECT_EQ(indexes, (std::vector<std::string>{"samples_by_agent_time"}));

  EXPECT_THROW(s.insert_sample(sample_record(1, "a", 9, 99)), DbError);  // finished
  EXPECT_THROW(exec(s.handle(), "DELETE FROM events WHERE experiment = 1", "q"), DbError);
  EXPECT_EQ(s.events(1).size(), 2u);
  s.insert_sample(sample_record(2, "a", 9, 99));  // running: still writable
  EXPECT_EQ(s.mark_unfinished_aborted(200), 1);
  EXPECT_THROW(s.insert_sample(sample_record(2, "a", 10, 100)), DbError);
}

TEST(MigrationTest, ReopeningIsANoOp) {
  TempStore f;
  write_v1_store(f.path());
  std::vector<std::string> schema;
  {
    Store s = Store::open(f.path());
    schema = schema_of(s.handle());
  }
  Store s = Store::open(f.path());
  EXPECT_EQ(s.schema_version(), kSchemaVersion);
  EXPECT_EQ(schema_of(s.handle()), schema);
  EXPECT_EQ(s.count_samples(1) + s.count_samples(2), 20);
}

TEST(MigrationTest, FreshAndMigratedStoresHaveTheSameSchema) {
  TempStore f;
  write_v1_store(f.path());
  Store migrated = Store::open(f.path());
  Store fresh = Store::open(":memory:");
  EXPECT_EQ(schema_of(fresh.handle()), schema_of(migrated.handle()));
}

TEST(MigrationTest, FailedStepLeavesTheStoreAtItsVersion) {
  TempStore f;
  write_v1_store(f.path());
  {
    DbHandle db = open_db(f.path(), SQLITE_OPEN_READWRITE);
    exec(db.get(), "ALTER TABLE samples ADD COLUMN mode TEXT", "hand edit");  // v2 adds it too
  }
  try {
    Store::open(f.path());
    ADD_FAILURE() << "migrated a store that cannot be";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find("migrate to v2"), std::string::npos) << e.what();
  }
  DbHandle db = open_db(f.path(), SQLITE_OPEN_READONLY);
  EXPECT_EQ(user_version(db.get()), 1);
  EXPECT_EQ(column(db.get(), "SELECT name FROM sqlite_master WHERE type = 'trigger'").size(), 0u);
  EXPECT_EQ(
      column(db.get(), "SELECT name FROM sqlite_master WHERE name = 'samples_agent_t'").size(), 1u);
  EXPECT_EQ(
      column(db.get(), "SELECT name FROM pragma_table_info('samples') WHERE name = 'overruns'")
          .size(),
      0u);
}

TEST(MigrationTest, ReadOnlyOpenDoesNotMigrate) {
  TempStore f;
  write_v1_store(f.path());
  try {
    Store::open(f.path(), Store::Mode::kReadOnly);
    ADD_FAILURE() << "opened a version-1 store read-only";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "run a current testbed-server or testbed-db on it once to migrate"),
              std::string::npos)
        << e.what();
  }
  DbHandle db = open_db(f.path(), SQLITE_OPEN_READONLY);
  EXPECT_EQ(user_version(db.get()), 1);
}

TEST(MigrationTest, CreateV1WantsAnEmptyDatabase) {
  Store s = Store::open(":memory:");
  EXPECT_THROW(create_v1(s.handle()), DbError);
}

}  // namespace
}  // namespace testbed::db
