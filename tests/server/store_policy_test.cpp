// Tests of server/store_policy.*: what the server does about the store's health
// (docs/database.md, "Faults"), driven with health values alone.
#include "server/store_policy.h"

#include <gtest/gtest.h>

namespace testbed::server {
namespace {

db::StoreHealth failing(const std::string& error) {
  db::StoreHealth h;
  h.ok = false;
  h.disk_full = true;
  h.error = error;
  h.failed_since = 1000.5;
  h.failures = 1;
  h.lost = 12;
  return h;
}

TEST(StorePolicy, AFailureStopsOnceAndBlocksStartsUntilTheStoreWritesAgain) {
  StorePolicy p;
  EXPECT_TRUE(p.recording());
  StoreReaction r = p.update({});
  EXPECT_FALSE(r.failed || r.recovered || r.recreated);

  r = p.update(failing("database or disk is full"));
  EXPECT_TRUE(r.failed);  // stop the running experiment, say so
  EXPECT_FALSE(r.recovered);
  EXPECT_FALSE(p.recording());
  for (int i = 0; i < 3; ++i) {  // still failing: said once, not every tick
    r = p.update(failing("database or disk is full"));
    EXPECT_FALSE(r.failed || r.recovered);
    EXPECT_FALSE(p.recording());
  }
  db::StoreHealth back;
  back.failures = 4;
  r = p.update(back);
  EXPECT_TRUE(r.recovered);
  EXPECT_FALSE(r.failed);
  EXPECT_TRUE(p.recording());
  EXPECT_FALSE(p.update(back).recovered);
}

TEST(StorePolicy, ARecreatedFileIsSaidOnceAndStopsNothing) {
  StorePolicy p;
  db::StoreHealth h;
  h.recreated = 1;
  h.incident = "t.db was deleted";
  StoreReaction r = p.update(h);
  EXPECT_TRUE(r.recreated);
  EXPECT_FALSE(r.failed);
  EXPECT_TRUE(p.recording());
  EXPECT_FALSE(p.update(h).recreated);
  h.recreated = 2;
  EXPECT_TRUE(p.update(h).recreated);
}

TEST(StorePolicy, TheApiShowsTheFailureAndNullsWhenOk) {
  const nlohmann::json ok = store_health_json({});
  EXPECT_EQ(ok["ok"], true);
  EXPECT_TRUE(ok["error"].is_null());
  EXPECT_TRUE(ok["failed_since"].is_null());
  const nlohmann::json bad = store_health_json(failing("database or disk is full"));
  EXPECT_EQ(bad["ok"], false);
  EXPECT_EQ(bad["disk_full"], true);
  EXPECT_EQ(bad["error"], "database or disk is full");
  EXPECT_EQ(bad["lost_samples"], 12);
  EXPECT_TRUE(bad["failed_since"].is_string());
}

}  // namespace
}  // namespace testbed::server
