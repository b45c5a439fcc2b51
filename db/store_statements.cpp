#include "db/store_statements.h"

#include <utility>

namespace testbed::db {

namespace {

const std::string kExperimentColumns =
    "id, name, kind, status, scenario, software_version, git_commit, created, started, ended, "
    "duration, time_scale, stop_reason, notes, tags";
const std::string kSampleColumns =
    "experiment, agent, t, seq, x, y, theta, v, omega, ex, ey, u1, u2, tau_r, tau_l, "
    "true_x, true_y, true_theta, latency, overruns, mode";

// Both follow the index (experiment, agent, t, seq), whose entries end with the rowid: no
// sort, and a page starts right after the last row of the one before.
const std::string kSamplesOfAgent = "SELECT " + kSampleColumns +
                                    ", rowid FROM samples WHERE experiment = ?1 AND agent = ?2"
                                    " AND t >= ?3 AND t <= ?4 AND (t, seq, rowid) > (?6, ?7, ?8)"
                                    " ORDER BY agent, t, seq, rowid LIMIT ?9";
const std::string kSamplesAll = "SELECT " + kSampleColumns +
                                ", rowid FROM samples WHERE experiment = ?1"
                                " AND t >= ?3 AND t <= ?4 AND (agent, t, seq, rowid) > (?5, ?6, ?7, ?8)"
                                " ORDER BY agent, t, seq, rowid LIMIT ?9";

}  // namespace

const std::string& samples_query(bool one_agent) {
  return one_agent ? kSamplesOfAgent : kSamplesAll;
}

void read_sample(const Stmt& s, SampleRecord& r) {
  r.experiment = s.int64(0);
  r.agent = s.text(1);
  r.t = s.real(2);
  r.seq = s.int64(3);
  double* const values[] = {&r.x,  &r.y,  &r.theta, &r.v,     &r.omega, &r.ex,
                            &r.ey, &r.u1, &r.u2,    &r.tau_r, &r.tau_l};
  int col = 4;
  for (double* v : values) *v = s.real_or_nan(col++);
  r.true_x = s.opt_real(15);
  r.true_y = s.opt_real(16);
  r.true_theta = s.opt_real(17);
  r.latency = s.opt_real(18);
  r.overruns = s.int64(19);
  r.mode = s.text(20);
}

Store::Statements::Statements(sqlite3* db)
    : begin(db, sqlite3_db_readonly(db, "main") == 1 ? "BEGIN" : "BEGIN IMMEDIATE", "begin"),
      commit(db, "COMMIT", "commit"),
      rollback(db, "ROLLBACK", "rollback"),
      user_version(db, "PRAGMA user_version", "read user_version"),
      max_experiment_id(db, "SELECT coalesce(max(id), 0) FROM experiments", "max experiment id"),
      insert_experiment(
          db,
          "INSERT INTO experiments (" + kExperimentColumns +
              ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)",
          "insert experiment"),
      insert_agent(
          db,
          "INSERT INTO experiment_agents (experiment, agent, daemon, plant, robot, params, "
          "leader, lx_off, ly_off, ly_comp, gains) "
          "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)",
          "insert agent"),
      // started/ended 0 keep the stored time: the start and the end are separate updates.
      update_status(
          db,
          "UPDATE experiments SET status = ?2, "
          "started = CASE WHEN ?3 > 0 THEN ?3 ELSE started END, "
          "ended = CASE WHEN ?4 > 0 THEN ?4 ELSE ended END, stop_reason = ?5 WHERE id = ?1",
          "update status"),
      insert_reference(
          db,
          "INSERT INTO \"references\" (experiment, seq, t, x, y, dx, dy, ddx, ddy, vd, "
          "omegad) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)",
          "insert reference"),
      insert_sample(db,
                    "INSERT INTO samples (" + kSampleColumns +
                        ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, "
                        "?15, ?16, ?17, ?18, ?19, ?20, ?21)",
                    "insert sample"),
      insert_event(db,
                   "INSERT INTO events (experiment, t, wall, agent, kind, detail) "
                   "VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                   "insert event"),
      set_notes(db, "UPDATE experiments SET notes = ?2 WHERE id = ?1", "set notes"),
      set_tags(db, "UPDATE experiments SET tags = ?2 WHERE id = ?1", "set tags"),
      add_tag(db,
              "UPDATE experiments SET tags = json_insert(tags, '$[#]', ?2) WHERE id = ?1 AND "
              "NOT EXISTS (SELECT 1 FROM json_each(experiments.tags) WHERE value = ?2)",
              "add tag"),
      experiment_exists(db, "SELECT 1 FROM experiments WHERE id = ?1", "find experiment"),
      unfinished(db,
                 "SELECT id, status, started, time_scale, duration FROM experiments "
                 "WHERE status IN ('created', 'running') ORDER BY id",
                 "find unfinished experiments"),
      abort(db,
            "UPDATE experiments SET status = 'aborted', ended = ?2, stop_reason = ?3 WHERE id = ?1",
            "mark aborted"),
      tags_append(db, "SELECT json_insert(?1, '$[#]', ?2)", "encode tags"),
      tags_parse(db, "SELECT value FROM json_each(?1) ORDER BY key", "decode tags"),
      experiment(db, "SELECT " + kExperimentColumns + " FROM experiments WHERE id = ?1",
                 "read experiment"),
      experiments(
          db,
          "SELECT " + kExperimentColumns + " FROM experiments ORDER BY id DESC LIMIT ?1 OFFSET ?2",
          "read experiments"),
      count_experiments(db, "SELECT count(*) FROM experiments", "count experiments"),
      agents(db,
             "SELECT experiment, agent, daemon, plant, robot, params, leader, lx_off, ly_off, "
             "ly_comp, gains FROM experiment_agents WHERE experiment = ?1 ORDER BY rowid",
             "read agents"),
      events(db,
             "SELECT id, experiment, t, wall, agent, kind, detail FROM events "
             "WHERE experiment = ?1 ORDER BY t, id",
             "read events"),
      references(
          db,
          "SELECT experiment, seq, t, x, y, dx, dy, ddx, ddy, vd, omegad FROM \"references\" "
          "WHERE experiment = ?1 ORDER BY seq",
          "read references"),
      count_samples(db, "SELECT count(*) FROM samples WHERE experiment = ?1", "count samples"),
      count_agent_samples(db, "SELECT count(*) FROM samples WHERE experiment = ?1 AND agent = ?2",
                          "count samples") {}

std::string Store::Statements::tags_json(const std::vector<std::string>& tags) {
  std::string json = "[]";
  for (const std::string& tag : tags) {
    std::string next;
    {
      auto scope = tags_append.scope();
      tags_append.bind(1, json).bind(2, tag);
      tags_append.step();
      next = tags_append.text(0);
    }
    json = std::move(next);
  }
  return json;
}

std::vector<std::string> Store::Statements::parse_tags(const std::string& json) {
  std::vector<std::string> tags;
  auto scope = tags_parse.scope();
  tags_parse.bind(1, json);
  while (tags_parse.step()) tags.push_back(tags_parse.text(0));
  return tags;
}

ExperimentRecord Store::Statements::read_experiment(const Stmt& s) {
  ExperimentRecord e;
  e.id = s.int64(0);
  e.name = s.text(1);
  e.kind = s.text(2);
  e.status = s.text(3);
  e.scenario = s.text(4);
  e.software_version = s.text(5);
  e.git_commit = s.text(6);
  e.created = s.real(7);
  e.started = s.real(8);
  e.ended = s.real(9);
  e.duration = s.real(10);
  e.time_scale = s.real(11);
  e.stop_reason = s.text(12);
  e.notes = s.text(13);
  e.tags = parse_tags(s.text(14));
  return e;
}

}  // namespace testbed::db
