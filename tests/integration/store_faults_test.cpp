// The store's faults with a running server (issue 12, items 10 and 11; docs/database.md,
// "Faults"): a full store stops the experiment, says so, and saves nothing it claims;
// on a real full disk the record is completed when space returns; a store file deleted
// mid-run is re-created and the run goes on recorded.
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/stat.h>

#include <cstdio>
#include <fstream>

#include "db/sqlite_util.h"
#include "db/store.h"
#include "tests/integration/faults.h"
#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

bool all_stopped(Testbed& tb) {
  const json robots = tb.get("/api/robots").body;
  if (robots.size() != kPentagon.size()) return false;
  for (const auto& r : robots)
    if (r["state"].is_null() || r["state"]["mode"] != "stopped") return false;
  return true;
}

std::string integrity(const db::Store& s) {
  db::Stmt st(s.handle(), "PRAGMA integrity_check", "integrity");
  return st.step() ? st.text(0) : "";
}

// Waits (hang guard) until experiment 1 has ended; returns it.
json ended(Testbed& tb, std::chrono::seconds guard = 60s) {
  json e;
  eventually([&] {
    e = tb.get("/api/experiments/1").body;
    return e["status"] != "running" && e["status"] != "created" && !e["status"].is_null();
  }, guard, 20ms);
  return e;
}

void start_pentagon(Testbed& tb, const std::vector<std::string>& extra) {
  std::vector<std::string> args = {"--time-scale", "2", "--run", tb.write_scenario("p.json", pentagon(600))};
  args.insert(args.end(), extra.begin(), extra.end());
  tb.start_server(args);
  for (const auto& a : kPentagon) tb.start_daemon(a);
}

// A store that fills (the writer's max_page_count, as a small disk would) stops the
// experiment with its controlled stop, says so at once in the API, refuses to claim a
// change it could not save, and starts nothing until it records again.
TEST(StoreFaults, AFullStoreStopsTheRobotsSaysSoAndClaimsNoWrite) {
  Testbed tb("store_full");
  start_pentagon(tb, {"--db-max-pages", "150"});
  const json e = ended(tb);
  ASSERT_EQ(e["status"], "stopped") << e.dump();
  EXPECT_EQ(e["stop_reason"].get<std::string>().rfind("store failed: ", 0), 0u) << e["stop_reason"];
  EXPECT_NE(e["stop_reason"].get<std::string>().find("full"), std::string::npos) << e["stop_reason"];
  EXPECT_GE(e["store"]["failures"].get<int>(), 1) << e["store"];
  std::printf("stopped at t = %.2f s: %s\n", e["t"].get<double>(), e["stop_reason"].get<std::string>().c_str());
  // (ok may be true again: once the robots stop, the few records left may fit.)
  const json store = tb.get("/api/store").body;
  EXPECT_GE(store["failures"].get<int>(), 1) << store;
  EXPECT_GT(store["lost_samples"].get<int>(), 0) << store;
  EXPECT_TRUE(eventually([&] { return all_stopped(tb); }, 10s)) << tb.get("/api/robots").body.dump();

  // A note that needs new pages (60 000 bytes: overflow pages) cannot be saved, and is not
  // claimed to be.
  const HttpResult big = tb.patch("/api/experiments/1", json{{"notes", std::string(60000, 'n')}}.dump());
  EXPECT_EQ(big.status, 507) << big.text.substr(0, 300);
  EXPECT_TRUE(big.body.contains("error"));
  // max_page_count refuses new pages only: a small change may still fit and be saved. What
  // must never happen is a 200 for a change that was not saved (checked after the restart).
  const HttpResult patch = tb.patch("/api/experiments/1", R"({"notes": "asked while full"})");
  EXPECT_TRUE(patch.status == 200 || patch.status == 507) << patch.text;
  if (patch.status == 507) {
    EXPECT_TRUE(patch.body.contains("error"));
  }
  std::printf("PATCH while full: %d %s\n", patch.status, patch.text.c_str());
  EXPECT_NE(tb.server().err().find("store_failed"), std::string::npos);
  EXPECT_EQ(tb.server().stop(), 0);

  // Restarted without the limit: the record is consistent (what could not be written is
  // not there; the unfinished experiment is aborted), and changes are saved again.
  const std::string path = (tb.dir() / "testbed.db").string();
  {
    db::Store s = db::Store::open(path, db::Store::Mode::kReadOnly);
    EXPECT_EQ(integrity(s), "ok");
  }
  tb.start_server({});
  const json after = tb.get("/api/experiments/1").body;
  EXPECT_TRUE(after["status"] == "aborted" || after["status"] == "stopped") << after["status"];
  EXPECT_EQ(after["notes"] == "asked while full", patch.status == 200) << after["notes"];
  EXPECT_NE(after["notes"].get<std::string>().size(), 60000u);
  EXPECT_EQ(tb.patch("/api/experiments/1", R"({"notes": "saved"})").status, 200);
  EXPECT_EQ(tb.get("/api/experiments/1").body["notes"], "saved");
}

// A small tmpfs mounted inside the test's folder (root only: skipped otherwise).
class SmallDisk {
 public:
  explicit SmallDisk(const fs::path& at) : at_(at) {
    fs::create_directories(at_);
    mounted_ = ::mount("tmpfs", at_.c_str(), "tmpfs", 0, "size=3m,mode=0700") == 0;
  }
  ~SmallDisk() {
    if (mounted_) ::umount2(at_.c_str(), MNT_DETACH);
  }
  bool mounted() const { return mounted_; }

 private:
  fs::path at_;
  bool mounted_ = false;
};

// A real full disk (a 3 MB tmpfs): the experiment stops, PATCH is 507; once space
// returns (a ballast file deleted) the store writes again and the record on disk is
// complete: stopped, with the failure's events and the lost samples counted.
TEST(StoreFaults, OnARealFullDiskTheRecordIsCompletedWhenSpaceReturns) {
  Testbed tb("store_disk");
  SmallDisk disk(tb.dir() / "small");  // unmounted before tb removes its folder
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
  const fs::path ballast = tb.dir() / "small" / "ballast";
  std::ofstream(ballast) << std::string(1 << 20, 'x');
  const fs::path token = tb.dir() / "token";
  std::ofstream(token) << "0123456789abcdef0123456789abcdef\n";
  fs::permissions(token, fs::perms::owner_read | fs::perms::owner_write);
  const std::string path = (tb.dir() / "small" / "testbed.db").string();
  start_pentagon(tb, {"--db", path, "--token-file", token.string()});
  const json e = ended(tb, 120s);
  ASSERT_EQ(e["status"], "stopped") << e.dump();
  EXPECT_EQ(e["stop_reason"].get<std::string>().rfind("store failed: ", 0), 0u) << e["stop_reason"];
  std::printf("stopped at t = %.2f s: %s\n", e["t"].get<double>(), e["stop_reason"].get<std::string>().c_str());
  EXPECT_TRUE(eventually([&] { return all_stopped(tb); }, 10s));
  // Never a 200 for a change not saved: 507 while the disk is full, or (if the few bytes
  // happened to fit in the WAL's old space) 200 and saved, checked below.
  const HttpResult patch = tb.patch("/api/experiments/1", R"({"notes": "asked while full"})");
  EXPECT_TRUE(patch.status == 200 || patch.status == 507) << patch.text;
  std::printf("PATCH while full: %d %s\n", patch.status, patch.text.c_str());
  if (patch.status == 200) {
    db::Store s = db::Store::open(path, db::Store::Mode::kReadOnly);
    EXPECT_EQ(s.experiment(1)->notes, "asked while full");
  }

  fs::remove(ballast);  // space returns
  EXPECT_TRUE(eventually([&] { return tb.get("/api/store").body["ok"] == true; }, 10s))
      << tb.get("/api/store").body.dump();
  EXPECT_EQ(tb.patch("/api/experiments/1", R"({"notes": "saved"})").status, 200);
  const json events = tb.get("/api/experiments/1/events").body;
  bool failed = false, dropped = false;
  for (const auto& ev : events) {
    failed |= ev["kind"] == "store_failed";
    dropped |= ev["kind"] == "dropped" && ev["detail"]["reason"] == "store write failed";
  }
  EXPECT_TRUE(failed) << events.dump();
  EXPECT_TRUE(dropped) << events.dump();
  EXPECT_EQ(tb.server().stop(), 0);
  db::Store s = db::Store::open(path, db::Store::Mode::kReadOnly);
  EXPECT_EQ(integrity(s), "ok");
  const auto rec = s.experiment(1);
  EXPECT_EQ(rec->status, "stopped");
  EXPECT_EQ(rec->notes, "saved");
}

// The store file deleted mid-run (with its -wal and -shm): said at once, re-created from
// the open connection, and the run goes on recorded: the samples before and after the
// delete are all in the file afterwards.
TEST(StoreFaults, ADeletedStoreFileIsRecreatedAndTheRunGoesOnRecorded) {
  Testbed tb("store_deleted");
  start_pentagon(tb, {});
  ASSERT_TRUE(eventually([&] {
    const json e = tb.get("/api/experiments/1").body;
    return e["status"] == "running" && e["t"].get<double>() > 3;
  }, 30s));
  const std::string path = (tb.dir() / "testbed.db").string();
  const double t_delete = tb.get("/api/experiments/1").body["t"];
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(path + suffix);
  const auto deleted_at = std::chrono::steady_clock::now();
  ASSERT_TRUE(eventually([&] { return tb.get("/api/store").body["recreated"] == 1; }, 10s, 5ms));
  const double seen_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - deleted_at).count();
  std::printf("re-created and said in the API %.0f ms after the delete (at t = %.2f s)\n", seen_ms, t_delete);
  EXPECT_EQ(tb.get("/api/experiments/1").body["status"], "running");
  ASSERT_TRUE(eventually([&] { return tb.get("/api/experiments/1").body["t"].get<double>() > t_delete + 4; }, 30s));
  EXPECT_EQ(tb.post("/api/experiments/1/stop").status, 200);
  EXPECT_EQ(tb.server().stop(), 0);
  EXPECT_NE(tb.server().err().find("was deleted"), std::string::npos);

  db::Store s = db::Store::open(path, db::Store::Mode::kReadOnly);
  EXPECT_EQ(integrity(s), "ok");
  EXPECT_EQ(s.experiment(1)->status, "stopped");
  bool recreated_event = false;
  for (const auto& ev : s.events(1)) recreated_event |= ev.kind == "store_recreated";
  EXPECT_TRUE(recreated_event);
  // Every robot's samples run on across the delete: no gap longer than 0.2 s.
  for (const auto& a : kPentagon) {
    db::SampleFilter f;
    f.agent = a;
    db::SampleCursor c = s.samples(1, f);
    db::SampleRecord r;
    double prev = -1, max_gap = 0, first = -1, last = 0;
    while (c.next(r)) {
      if (r.mode != "running") continue;
      if (first < 0) first = r.t;
      if (prev >= 0) max_gap = std::max(max_gap, r.t - prev);
      prev = last = r.t;
    }
    EXPECT_LT(first, t_delete - 2) << a;
    EXPECT_GT(last, t_delete + 3) << a;
    EXPECT_LT(max_gap, 0.2) << a;
  }
}

}  // namespace
}  // namespace testbed::it
