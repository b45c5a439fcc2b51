// db::Store on ":memory:": round trips, ordering and filters, immutability, aborting
// what a dead server left, foreign keys. File-backed cases (WAL, readers beside the
// writer, bad files, ingest rate) are in store_file_test.cpp.
#include "db/store.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "db/sqlite_util.h"
#include "tests/db/store_test_util.h"

namespace testbed::db {
namespace {

using test::agent_record;
using test::event_record;
using test::expect_same;
using test::experiment_record;
using test::read_all;
using test::reference_record;
using test::sample_record;

Store memory() { return Store::open(":memory:"); }

TEST(StoreTest, OpensEmptyCurrentStore) {
  Store s = memory();
  EXPECT_EQ(s.schema_version(), kSchemaVersion);
  EXPECT_EQ(s.count_experiments(), 0);
  EXPECT_EQ(s.max_experiment_id(), 0);
  EXPECT_FALSE(s.experiment(1).has_value());
}

TEST(StoreTest, ExperimentRoundTripWithAwkwardTags) {
  Store s = memory();
  ExperimentRecord e = experiment_record(7, "running");
  e.tags = {"plain", "say \"hi\"", "C:\\path\\", "tab\there\nnewline", "ünïcødé ✓ 🤖",
            "",      "[]{},:"};
  s.insert_experiment(e);
  const auto back = s.experiment(7);
  ASSERT_TRUE(back.has_value());
  expect_same(*back, e);
  EXPECT_EQ(s.max_experiment_id(), 7);

  // What is stored is a JSON array that SQLite itself reads back tag for tag.
  Stmt q(s.handle(),
         "SELECT value FROM experiments, json_each(experiments.tags) WHERE experiments.id = 7",
         "q");
  std::vector<std::string> via_sql;
  while (q.step()) via_sql.push_back(q.text(0));
  EXPECT_EQ(via_sql, e.tags);
}

TEST(StoreTest, TagsEditedInSqlReadBack) {
  Store s = memory();
  s.insert_experiment(experiment_record(1, "finished"));
  Stmt u(s.handle(), "UPDATE experiments SET tags = ?1 WHERE id = 1", "q");
  u.bind(1, std::string_view(R"(["caf\u00e9", "\ud83e\udd16", "a\/b", "q\"uote"])"));
  u.run();
  EXPECT_EQ(s.experiment(1)->tags, (std::vector<std::string>{"café", "🤖", "a/b", "q\"uote"}));
  u.bind(1, std::string_view("{\"not\": \"an array\"}"));
  EXPECT_THROW(u.run(), DbError);  // CHECK (json_type(tags) = 'array')
}

TEST(StoreTest, CreateExperimentNeverReusesAnId) {
  Store s = memory();
  EXPECT_EQ(s.create_experiment(experiment_record(0, "created")), 1);
  s.insert_experiment(experiment_record(10, "created"));
  EXPECT_EQ(s.create_experiment(experiment_record(0, "created")), 11);
  exec(s.handle(), "DELETE FROM experiments WHERE id = 11", "delete");  // unfinished: allowed
  EXPECT_EQ(s.max_experiment_id(), 10);
  EXPECT_EQ(s.create_experiment(experiment_record(0, "created")), 12);
  EXPECT_THROW(s.insert_experiment(experiment_record(0, "created")), DbError);
  EXPECT_THROW(s.insert_experiment(experiment_record(10, "created")), DbError);  // duplicate
}

TEST(StoreTest, ChecksRefuseUnknownKindAndStatus) {
  Store s = memory();
  ExperimentRecord e = experiment_record(1, "running");
  e.kind = "batch";
  EXPECT_THROW(s.insert_experiment(e), DbError);
  e = experiment_record(1, "paused");
  EXPECT_THROW(s.insert_experiment(e), DbError);
  s.insert_experiment(experiment_record(1, "running"));
  EXPECT_THROW(s.update_status(1, "paused", 0, 0, ""), DbError);
  EXPECT_EQ(s.experiment(1)->status, "running");
}

TEST(StoreTest, ChildRecordsRoundTrip) {
  Store s = memory();
  s.insert_experiment(experiment_record(3, "running"));
  const AgentRecord a1 = agent_record(3, "leader"), a2 = agent_record(3, "follower");
  s.insert_agent(a1);
  s.insert_agent(a2);
  const auto agents = s.agents(3);
  ASSERT_EQ(agents.size(), 2u);  // in insertion order, as the scenario lists them
  expect_same(agents[0], a1);
  expect_same(agents[1], a2);

  const ReferenceRecord r1 = reference_record(3, 2), r0 = reference_record(3, 1);
  s.insert_reference(r1);
  s.insert_reference(r0);
  const auto refs = s.references(3);
  ASSERT_EQ(refs.size(), 2u);  // by seq
  expect_same(refs[0], r0);
  expect_same(refs[1], r1);

  EventRecord e1 = event_record(3, 2.5, "lost");
  e1.agent = "leader";
  EventRecord e0 = event_record(3, 0.5, "joined");  // agent: NULL
  e1.id = s.insert_event(e1);
  e0.id = s.insert_event(e0);
  EXPECT_GT(e0.id, e1.id);
  const auto events = s.events(3);
  ASSERT_EQ(events.size(), 2u);  // by t
  expect_same(events[0], e0);
  expect_same(events[1], e1);
  EXPECT_TRUE(s.agents(4).empty());
}

TEST(StoreTest, SampleRoundTripWithNullsAndNaN) {
  Store s = memory();
  s.insert_experiment(experiment_record(1, "running"));
  SampleRecord full = sample_record(1, "a", 0.25, 1);
  SampleRecord bare = sample_record(1, "b", 0.25, 1);
  bare.true_x = bare.true_y = bare.true_theta = bare.latency = std::nullopt;
  SampleRecord nan = sample_record(1, "c", 0.25, 1);
  nan.ex = std::nan("");  // SQLite has no NaN: stored as NULL, read back as NaN
  nan.true_x = std::nan("");
  for (const auto* r : {&full, &bare, &nan}) s.insert_sample(*r);

  const auto rows = read_all(s, 1);
  ASSERT_EQ(rows.size(), 3u);
  expect_same(rows[0], full);
  expect_same(rows[1], bare);
  EXPECT_TRUE(std::isnan(rows[2].ex));
  EXPECT_FALSE(rows[2].true_x.has_value());  // a NaN truth reads as "not simulated"
  EXPECT_EQ(rows[2].ey, nan.ey);
}

TEST(StoreTest, ExperimentsNewestFirstInPages) {
  Store s = memory();
  for (int id : {3, 1, 7, 5, 2, 6, 4}) s.insert_experiment(experiment_record(id, "created"));
  const auto ids = [&](int limit, int offset) {
    std::vector<std::int64_t> out;
    for (const auto& e : s.experiments(limit, offset)) out.push_back(e.id);
    return out;
  };
  EXPECT_EQ(ids(3, 0), (std::vector<std::int64_t>{7, 6, 5}));
  EXPECT_EQ(ids(3, 3), (std::vector<std::int64_t>{4, 3, 2}));
  EXPECT_EQ(ids(3, 6), (std::vector<std::int64_t>{1}));
  EXPECT_TRUE(ids(3, 9).empty());
  EXPECT_EQ(ids(-1, 0).size(), 7u);  // negative limit: no limit
  EXPECT_EQ(s.count_experiments(), 7);
  expect_same(s.experiments(1, 2).front(), experiment_record(5, "created"));
}

// Samples of three agents, inserted interleaved and out of time order.
class SampleQueryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    s_.insert_experiment(experiment_record(1, "running"));
    s_.insert_experiment(experiment_record(2, "running"));
    std::vector<SampleRecord> rows;
    for (const char* agent : {"b", "a", "c"})
      for (int i = 0; i < 50; ++i) rows.push_back(sample_record(1, agent, 0.1 * i, 100 - i));
    rows.push_back(sample_record(1, "a", 0.1 * 7, 500));  // same t as another: seq decides
    rows.push_back(sample_record(2, "a", 1.0, 1));        // another experiment
    std::mt19937 rng(42);
    std::shuffle(rows.begin(), rows.end(), rng);
    s_.begin();
    for (const auto& r : rows) s_.insert_sample(r);
    s_.commit();
  }
  Store s_ = memory();
};

TEST_F(SampleQueryTest, OrderedByAgentTimeSeq) {
  const auto rows = read_all(s_, 1);
  ASSERT_EQ(rows.size(), 151u);
  for (std::size_t i = 1; i < rows.size(); ++i) {
    const auto& p = rows[i - 1];
    const auto& q = rows[i];
    EXPECT_TRUE(std::tie(p.agent, p.t, p.seq) < std::tie(q.agent, q.t, q.seq)) << i;
    EXPECT_EQ(q.experiment, 1);
  }
  EXPECT_EQ(rows.front().agent, "a");
  EXPECT_EQ(rows.back().agent, "c");
}

TEST_F(SampleQueryTest, FiltersByAgentAndInclusiveTimeRange) {
  const auto a = read_all(s_, 1, {"a", {}, {}});
  ASSERT_EQ(a.size(), 51u);
  EXPECT_TRUE(std::all_of(a.begin(), a.end(), [](const auto& r) { return r.agent == "a"; }));
  EXPECT_EQ(a[7].seq, 93);  // t = 0.7: seq 93, then 500
  EXPECT_EQ(a[8].seq, 500);

  const double from = 0.1 * 10, to = 0.1 * 19;  // exactly representable as stored
  const auto range = read_all(s_, 1, {std::nullopt, from, to});
  EXPECT_EQ(range.size(), 30u);  // 10 per agent, both ends included
  for (const auto& r : range) EXPECT_TRUE(r.t >= from && r.t <= to);

  const auto b_from = read_all(s_, 1, {"b", 0.1 * 45, std::nullopt});
  ASSERT_EQ(b_from.size(), 5u);
  EXPECT_EQ(b_from.front().t, 0.1 * 45);
  EXPECT_EQ(read_all(s_, 1, {"c", std::nullopt, 0.0}).size(), 1u);
  EXPECT_TRUE(read_all(s_, 1, {"a", 3.0, 2.0}).empty());
  EXPECT_TRUE(read_all(s_, 1, {"nobody", {}, {}}).empty());
  EXPECT_TRUE(read_all(s_, 3).empty());
}

TEST_F(SampleQueryTest, Counts) {
  EXPECT_EQ(s_.count_samples(1), 151);
  EXPECT_EQ(s_.count_samples(1, "a"), 51);
  EXPECT_EQ(s_.count_samples(1, "b"), 50);
  EXPECT_EQ(s_.count_samples(1, "nobody"), 0);
  EXPECT_EQ(s_.count_samples(2), 1);
  EXPECT_EQ(s_.count_samples(9), 0);
}

TEST_F(SampleQueryTest, CursorsAreIndependentAndMovable) {
  SampleCursor c1 = s_.samples(1, {"a", {}, {}});
  SampleCursor c2 = s_.samples(1, {"b", {}, {}});
  SampleRecord r1, r2;
  int n = 0;
  while (c2.next(r2)) {  // interleaved: b has 50 rows, a 51
    ASSERT_TRUE(c1.next(r1)) << n;
    EXPECT_EQ(r1.agent, "a");
    EXPECT_EQ(r2.agent, "b");
    ++n;
  }
  EXPECT_EQ(n, 50);
  ASSERT_TRUE(c1.next(r1));
  EXPECT_FALSE(c1.next(r1));
  EXPECT_FALSE(c2.next(r2));  // stays at the end
  SampleCursor moved = std::move(c2);
  EXPECT_FALSE(moved.next(r2));
  SampleCursor c3 = s_.samples(1);
  c3 = s_.samples(2);
  ASSERT_TRUE(c3.next(r1));
  EXPECT_EQ(r1.experiment, 2);
}

TEST_F(SampleQueryTest, RollbackDiscardsTheBatch) {
  s_.begin();
  for (int i = 0; i < 10; ++i) s_.insert_sample(sample_record(1, "d", i, i));
  EXPECT_EQ(s_.count_samples(1, "d"), 10);
  s_.rollback();
  EXPECT_EQ(s_.count_samples(1, "d"), 0);
  EXPECT_EQ(s_.count_samples(1), 151);
}

TEST(StoreTest, StatusTransitionsKeepUnsetTimes) {
  Store s = memory();
  s.insert_experiment(experiment_record(1, "created"));
  s.update_status(1, "running", 1000.5, 0, "");
  auto e = *s.experiment(1);
  EXPECT_EQ(e.status, "running");
  EXPECT_EQ(e.started, 1000.5);
  EXPECT_EQ(e.ended, 0);
  s.update_status(1, "finished", 0, 1060.25, "duration reached");
  e = *s.experiment(1);
  EXPECT_EQ(e.status, "finished");
  EXPECT_EQ(e.started, 1000.5);
  EXPECT_EQ(e.ended, 1060.25);
  EXPECT_EQ(e.stop_reason, "duration reached");
  EXPECT_THROW(s.update_status(2, "running", 1, 0, ""), DbError);
}

TEST(StoreTest, UnfinishedExperimentsCanBeEditedAndDeleted) {
  Store s = memory();
  s.insert_experiment(experiment_record(1, "running"));
  s.insert_agent(agent_record(1, "a"));
  s.insert_sample(sample_record(1, "a", 0, 0));
  s.insert_reference(reference_record(1, 0));
  s.insert_event(event_record(1, 0, "joined"));
  exec(s.handle(), "UPDATE samples SET x = 9 WHERE experiment = 1", "update");
  EXPECT_EQ(read_all(s, 1).at(0).x, 9);
  exec(s.handle(), "DELETE FROM experiments WHERE id = 1", "delete");  // cascades
  EXPECT_EQ(s.count_samples(1), 0);
  EXPECT_TRUE(s.agents(1).empty());
  EXPECT_TRUE(s.references(1).empty());
  EXPECT_TRUE(s.events(1).empty());
}

TEST(StoreTest, ForeignKeysRefuseOrphans) {
  Store s = memory();
  const auto refused = [](auto&& write) {
    try {
      write();
    } catch (const DbError& e) {
      return std::string(e.what()).find("FOREIGN KEY constraint failed") != std::string::npos;
    }
    return false;
  };
  EXPECT_TRUE(refused([&] { s.insert_sample(sample_record(99, "a", 0, 0)); }));
  EXPECT_TRUE(refused([&] { s.insert_reference(reference_record(99, 0)); }));
  EXPECT_TRUE(refused([&] { s.insert_event(event_record(99, 0, "joined")); }));
  EXPECT_TRUE(refused([&] { s.insert_agent(agent_record(99, "a")); }));
  EXPECT_EQ(s.count_samples(99), 0);
  EXPECT_FALSE(s.set_notes(99, "x"));
  EXPECT_FALSE(s.set_tags(99, {"x"}));
  EXPECT_FALSE(s.add_tag(99, "x"));
}

TEST(StoreTest, MarkUnfinishedAborted) {
  Store s = memory();
  s.insert_experiment(experiment_record(1, "created"));
  ExperimentRecord running = experiment_record(2, "running");
  running.started = 5000;
  running.time_scale = 0.5;
  s.insert_experiment(running);
  s.insert_experiment(experiment_record(3, "finished"));
  s.insert_experiment(experiment_record(4, "stopped"));
  const ExperimentRecord finished = *s.experiment(3), stopped = *s.experiment(4);

  s.begin();  // also inside the caller's transaction
  EXPECT_EQ(s.mark_unfinished_aborted(5010), 2);
  s.commit();
  for (std::int64_t id : {1, 2}) {
    const auto e = *s.experiment(id);
    EXPECT_EQ(e.status, "aborted");
    EXPECT_EQ(e.ended, 5010);
    EXPECT_NE(e.stop_reason, "");
    const auto events = s.events(id);
    ASSERT_EQ(events.size(), 1u);
    EXPECT_EQ(events[0].kind, "aborted");
    EXPECT_EQ(events[0].wall, 5010);
    EXPECT_FALSE(events[0].agent.has_value());
    Stmt q(s.handle(), "SELECT json_extract(?1, '$.previous_status')", "q");
    q.bind(1, events[0].detail);
    ASSERT_TRUE(q.step());
    EXPECT_EQ(q.text(0), id == 1 ? "created" : "running");
  }
  EXPECT_EQ(s.events(1)[0].t, 0);  // never started
  EXPECT_EQ(s.events(2)[0].t, 5);  // 10 s of wall time at half speed
  expect_same(*s.experiment(3), finished);
  expect_same(*s.experiment(4), stopped);
  EXPECT_TRUE(s.events(3).empty());
  EXPECT_EQ(s.mark_unfinished_aborted(6000), 0);
  EXPECT_EQ(s.experiment(1)->ended, 5010);
}

// A finished experiment (each end status) with a row in every child table.
class ImmutabilityTest : public ::testing::TestWithParam<const char*> {
 protected:
  struct Snapshot {
    ExperimentRecord experiment;
    std::vector<AgentRecord> agents;
    std::vector<ReferenceRecord> references;
    std::vector<SampleRecord> samples;
    std::vector<EventRecord> events;
  };

  void SetUp() override {
    s_.insert_experiment(experiment_record(1, "running"));
    s_.insert_agent(agent_record(1, "a"));
    s_.insert_reference(reference_record(1, 0));
    s_.insert_sample(sample_record(1, "a", 0, 0));
    s_.insert_event(event_record(1, 0, "joined"));
    s_.update_status(1, GetParam(), 0, 1.7e9 + 100, "test");  // running → an end status
    before_ = snapshot();
  }

  Snapshot snapshot() const {
    return {*s_.experiment(1), s_.agents(1), s_.references(1), read_all(s_, 1), s_.events(1)};
  }

  template <class T>
  static void expect_same_rows(const std::vector<T>& a, const std::vector<T>& b) {
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) expect_same(a[i], b[i]);
  }

  void expect_unchanged() const {
    const Snapshot now = snapshot();
    expect_same(now.experiment, before_.experiment);
    expect_same_rows(now.agents, before_.agents);
    expect_same_rows(now.references, before_.references);
    expect_same_rows(now.samples, before_.samples);
    expect_same_rows(now.events, before_.events);
  }

  // The change is refused with the triggers' message, and nothing changed.
  template <class F>
  void expect_refused(F&& change, const std::string& what) {
    try {
      change();
      ADD_FAILURE() << what << ": accepted";
    } catch (const DbError& e) {
      EXPECT_NE(std::string(e.what()).find("its record is immutable"), std::string::npos)
          << what << ": " << e.what();
    }
    expect_unchanged();
  }

  Store s_ = memory();
  Snapshot before_;
};

TEST_P(ImmutabilityTest, StoreWritesAreRefused) {
  expect_refused([&] { s_.insert_sample(sample_record(1, "a", 1, 1)); }, "insert_sample");
  expect_refused([&] { s_.insert_reference(reference_record(1, 1)); }, "insert_reference");
  expect_refused([&] { s_.insert_event(event_record(1, 1, "lost")); }, "insert_event");
  expect_refused([&] { s_.insert_agent(agent_record(1, "b")); }, "insert_agent");
  expect_refused([&] { s_.update_status(1, "running", 0, 0, ""); }, "update_status running");
  expect_refused([&] { s_.update_status(1, GetParam(), 0, 2e9, "again"); }, "update_status again");
  expect_refused([&] { s_.insert_experiment(experiment_record(1, "created")); },
                 "insert_experiment");
  EXPECT_EQ(s_.mark_unfinished_aborted(2e9), 0);
  expect_unchanged();
}

TEST_P(ImmutabilityTest, SqlChangesAreRefused) {
  for (const char* sql : {
           "INSERT INTO samples (experiment, agent, t, seq) VALUES (1, 'z', 9, 9)",
           "UPDATE samples SET x = 0",
           "DELETE FROM samples",
           "UPDATE \"references\" SET x = 0",
           "DELETE FROM \"references\"",
           "INSERT INTO events (experiment, t, wall, kind) VALUES (1, 9, 9, 'x')",
           "UPDATE events SET kind = 'x'",
           "DELETE FROM events",
           "UPDATE experiment_agents SET robot = 'x'",
           "DELETE FROM experiment_agents",
           "REPLACE INTO experiment_agents (experiment, agent) VALUES (1, 'a')",
           "UPDATE experiments SET name = 'renamed'",
           "UPDATE experiments SET status = 'running'",
           "UPDATE experiments SET ended = 0, notes = 'x'",
           "DELETE FROM experiments",
           "INSERT OR REPLACE INTO experiments (id, kind, status) VALUES (1, 'live', 'running')",
       })
    expect_refused([&] { exec(s_.handle(), sql, sql); }, sql);
}

TEST_P(ImmutabilityTest, RowsCannotMoveInOrOut) {
  s_.insert_experiment(experiment_record(2, "running"));
  s_.insert_sample(sample_record(2, "a", 5, 5));
  expect_refused(
      [&] { exec(s_.handle(), "UPDATE samples SET experiment = 1 WHERE experiment = 2", "in"); },
      "move in");
  expect_refused(
      [&] { exec(s_.handle(), "UPDATE samples SET experiment = 2 WHERE experiment = 1", "out"); },
      "move out");
  EXPECT_EQ(s_.count_samples(2), 1);
}

TEST_P(ImmutabilityTest, NotesAndTagsStayEditable) {
  EXPECT_TRUE(s_.set_notes(1, "wheel slipped at t = 12 s"));
  EXPECT_TRUE(s_.set_tags(1, {"slip"}));
  EXPECT_TRUE(s_.add_tag(1, "review"));
  EXPECT_TRUE(s_.add_tag(1, "review"));  // idempotent
  exec(s_.handle(), "UPDATE experiments SET notes = notes || '!' WHERE id = 1", "notes");
  ExperimentRecord expected = before_.experiment;
  expected.notes = "wheel slipped at t = 12 s!";
  expected.tags = {"slip", "review"};
  expect_same(*s_.experiment(1), expected);
}

INSTANTIATE_TEST_SUITE_P(EndStatuses, ImmutabilityTest,
                         ::testing::Values("finished", "stopped", "aborted"));

}  // namespace
}  // namespace testbed::db
