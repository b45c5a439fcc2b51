// The SQL of every statement a Store runs, prepared once per connection
// (Store::Statements), and the row readers the Store and its SampleCursor share.
// Private to db/.
#pragma once

#include <string>
#include <vector>

#include "db/sqlite_util.h"
#include "db/store.h"

namespace testbed::db {

struct Store::Statements {
  explicit Statements(sqlite3* db);
  std::string tags_json(const std::vector<std::string>& tags);  // a JSON array of strings
  std::vector<std::string> parse_tags(const std::string& json);
  ExperimentRecord read_experiment(const Stmt& s);  // the row s is on

  // Readers take no write lock; the writer takes it at BEGIN, so it never has to upgrade.
  Stmt begin, commit, rollback, user_version, max_experiment_id;
  Stmt insert_experiment, insert_agent, update_status, insert_reference, insert_sample;
  Stmt insert_event, set_notes, set_tags, add_tag, experiment_exists, unfinished, abort;
  // Tags go through SQLite's own JSON functions: no escaper or parser of ours.
  Stmt tags_append, tags_parse;
  Stmt experiment, experiments, count_experiments, agents, events, references;
  Stmt count_samples, count_agent_samples;
};

// The sample cursor's query: ?1 experiment, ?2 agent (one_agent only), ?3..?4 the time
// range, ?5..?8 the (agent, t, seq, rowid) the page starts after (?5 not in one_agent),
// ?9 the page's rows; rows in (agent, t, seq, rowid) order, straight from the index, the
// rowid in column 21.
const std::string& samples_query(bool one_agent);

// The row s is on, from samples_query().
void read_sample(const Stmt& s, SampleRecord& r);

}  // namespace testbed::db
