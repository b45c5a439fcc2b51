// Checks of the experiment store after a crash, shared by the crash tests: the file's
// integrity and the record a restarted server leaves of the experiment it lost.
#pragma once

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <string>

#include "db/store.h"
#include "tests/integration/harness.h"

namespace testbed::it {

// `PRAGMA integrity_check` of the store at `path` ("ok" when intact).
inline std::string integrity(const std::string& path) {
  sqlite3* db = nullptr;
  sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr);
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db, "PRAGMA integrity_check", -1, &st, nullptr);
  std::string out = sqlite3_step(st) == SQLITE_ROW
                        ? reinterpret_cast<const char*>(sqlite3_column_text(st, 0))
                        : "?";
  sqlite3_finalize(st);
  sqlite3_close(db);
  return out;
}

// After a restart on the store at `path`: the server said it marked experiment 1 aborted,
// the file is intact, and the record says aborted with an `aborted` event.
inline void expect_aborted_record(Testbed& tb, const std::string& path) {
  EXPECT_NE(tb.server().err().find("1 left unfinished by a previous server marked aborted"),
            std::string::npos)
      << tb.server().err();
  EXPECT_EQ(integrity(path), "ok");
  db::Store store = db::Store::open(path, db::Store::Mode::kReadOnly);
  const auto e = store.experiment(1);
  ASSERT_TRUE(e);
  EXPECT_EQ(e->status, "aborted");
  bool aborted_event = false;
  for (const auto& ev : store.events(1)) aborted_event |= ev.kind == "aborted";
  EXPECT_TRUE(aborted_event);
}

// The experiment time of the newest stored sample of `agent` in experiment 1, or -1.
inline double newest_sample_t(const db::Store& store, const std::string& agent) {
  double t_last = -1;
  db::SampleFilter f;
  f.agent = agent;
  db::SampleCursor c = store.samples(1, f);
  db::SampleRecord s;
  while (c.next(s)) t_last = s.t;
  return t_last;
}

}  // namespace testbed::it
