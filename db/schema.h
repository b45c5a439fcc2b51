// The store's schema, versioned by PRAGMA user_version, and its forward migrations
// (docs/database.md). Version 1 is the first schema; version 2 (kSchemaVersion) adds
// samples.overruns and samples.mode, the (experiment, agent, t, seq) sample index and
// the immutability triggers. Every store, new or old, reaches the current schema through
// the same steps, so a fresh store and a migrated one have the same schema.
#pragma once

struct sqlite3;

namespace testbed::db {

int user_version(sqlite3* db);

// Creates the version-1 schema in an empty database (user_version 0, no tables) in one
// transaction and sets user_version 1. For migration tests; Store::open calls migrate().
void create_v1(sqlite3* db);

// Brings the database to kSchemaVersion, one transaction per step (a step that fails
// leaves the previous version intact). Throws DbError when the database is newer than
// this build, or has user_version 0 but tables of its own (not a testbed store).
void migrate(sqlite3* db);

// Throws DbError unless the database is a current store (read-only opens, which never
// migrate).
void check_current(sqlite3* db);

// Throws DbError when the database cannot become a store of this build: a newer
// schema, or user_version 0 with tables of its own. Changes nothing.
void check_migratable(sqlite3* db);

}  // namespace testbed::db
