// Tests server/static_files.* and server/scenario_api.*: the dashboard's files and the
// scenario routes, through the Router without sockets, on files in a temporary folder.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "server/scenario_api.h"
#include "server/static_files.h"
#include "tests/server/http_test_client.h"

namespace testbed::server {
namespace {

using namespace test;
namespace fs = std::filesystem;

class DashboardRoutes : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("dashboard_routes_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "web");
    fs::create_directories(dir_ / "vendor");
    fs::create_directories(dir_ / "scenarios");
    write("web/index.html", "<!doctype html><title>t</title>");
    write("web/app.js", "export const x = 1;\n");
    write("web/.secret", "no");
    write("vendor/uPlot.iife.min.js", "var uPlot;");
    write("secret.txt", "outside");
    write("scenarios/circle.json", R"({"name": "c", "duration": 5,
      "reference": {"type": "circle", "speed": 0.5, "turn_rate": 0.1, "start": [0, 0, 0]},
      "agents": [{"id": "a1", "robot": "agent1", "leader": "reference", "start": [0, -1, 0]}]})");
    write("scenarios/broken.json", R"({"name": "b"})");
    add_static_routes(router_, {dir_ / "web", dir_ / "vendor"});
    add_scenario_routes(router_, dir_ / "scenarios");
  }
  void TearDown() override { fs::remove_all(dir_); }
  void write(const std::string& rel, const std::string& text) { std::ofstream(dir_ / rel) << text; }
  HttpResponse call(const std::string& method, const std::string& target, const std::string& body = "") {
    HttpRequest r = request(method, target);
    r.body = body;
    HttpResponse out;
    router_.dispatch_async(r, [&out](HttpResponse response) { out = std::move(response); });
    return out;  // no worker pool: every route answers before dispatch_async returns
  }

  fs::path dir_;
  Router router_;
};

TEST_F(DashboardRoutes, ServesIndexFilesAndVendorWithTheirTypes) {
  const HttpResponse index = call("GET", "/");
  EXPECT_EQ(index.status, 200);
  EXPECT_EQ(index.content_type, "text/html; charset=utf-8");
  EXPECT_EQ(index.body, "<!doctype html><title>t</title>");
  const HttpResponse js = call("GET", "/app.js");
  EXPECT_EQ(js.status, 200);
  EXPECT_EQ(js.content_type, "text/javascript; charset=utf-8");
  EXPECT_EQ(js.body, "export const x = 1;\n");
  const HttpResponse vendor = call("GET", "/vendor/uPlot.iife.min.js");
  EXPECT_EQ(vendor.status, 200);
  EXPECT_EQ(vendor.body, "var uPlot;");
  EXPECT_EQ(check_static_files({dir_ / "web", dir_ / "vendor"}), "");
}

TEST_F(DashboardRoutes, NothingOutsideTheFoldersNorHiddenFiles) {
  EXPECT_EQ(call("GET", "/..%2Fsecret.txt").status, 404);
  EXPECT_EQ(call("GET", "/vendor/..%2F..%2Fsecret.txt").status, 404);
  EXPECT_EQ(call("GET", "/.secret").status, 404);
  EXPECT_EQ(call("GET", "/missing.js").status, 404);
  EXPECT_EQ(call("GET", "/web/index.html").status, 404);  // flat: no sub-folders
  EXPECT_EQ(call("POST", "/app.js").status, 405);
}

TEST_F(DashboardRoutes, SaysWhatIsMissingForTheDashboard) {
  EXPECT_NE(check_static_files({dir_ / "nowhere", dir_ / "vendor"}).find("index.html"), std::string::npos);
  EXPECT_NE(check_static_files({dir_ / "web", dir_ / "nowhere"}).find("uPlot"), std::string::npos);
}

TEST(ContentTypeTest, KnownAndUnknownExtensions) {
  EXPECT_EQ(content_type_for("a.css"), "text/css; charset=utf-8");
  EXPECT_EQ(content_type_for("a.svg"), "image/svg+xml");
  EXPECT_EQ(content_type_for("a.bin"), "application/octet-stream");
  EXPECT_EQ(content_type_for("noext"), "application/octet-stream");
}

TEST_F(DashboardRoutes, ListsScenarioFilesWithSummaryOrError) {
  const json list = body_of(call("GET", "/api/scenarios"));
  ASSERT_EQ(list["scenarios"].size(), 2u);
  EXPECT_EQ(list["scenarios"][0]["name"], "broken");  // sorted by file name
  EXPECT_NE(list["scenarios"][0]["error"].get<std::string>().find("duration: required"), std::string::npos);
  EXPECT_EQ(list["scenarios"][1]["name"], "circle");
  EXPECT_EQ(list["scenarios"][1]["title"], "c");
  EXPECT_EQ(list["scenarios"][1]["agents"], 1);
  EXPECT_EQ(list["scenarios"][1]["duration"], 5.0);
  EXPECT_EQ(list["scenarios"][1]["reference"], "circle");
}

TEST_F(DashboardRoutes, GivesOneScenarioAsWrittenAnd404ForOthers) {
  const HttpResponse r = call("GET", "/api/scenarios/circle");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(body_of(r)["agents"][0]["id"], "a1");
  EXPECT_EQ(call("GET", "/api/scenarios/nope").status, 404);
  EXPECT_EQ(call("GET", "/api/scenarios/..%2Fsecret").status, 404);
}

TEST_F(DashboardRoutes, CheckAnswersLikeCreateWithoutCreating) {
  std::ifstream in(dir_ / "scenarios/circle.json");
  const std::string good((std::istreambuf_iterator<char>(in)), {});
  const HttpResponse ok = call("POST", "/api/scenarios/check", good);
  EXPECT_EQ(ok.status, 200);
  EXPECT_EQ(body_of(ok)["ok"], true);
  EXPECT_EQ(body_of(ok)["agents"], json::array({"a1"}));
  json bad = json::parse(good);
  bad["agents"][0]["offset"] = "wide";
  const HttpResponse no = call("POST", "/api/scenarios/check", bad.dump());
  EXPECT_EQ(no.status, 200);
  EXPECT_EQ(body_of(no)["ok"], false);
  EXPECT_EQ(body_of(no)["path"], "agents[0].offset");
  EXPECT_NE(body_of(no)["error"].get<std::string>().find("agents[0].offset"), std::string::npos);
  EXPECT_EQ(body_of(call("POST", "/api/scenarios/check", "{not json"))["ok"], false);
  EXPECT_EQ(call("POST", "/api/scenarios/check", "").status, 400);
}

TEST_F(DashboardRoutes, ReferencePathSamplesTheTrajectoryOverTheDuration) {
  std::ifstream in(dir_ / "scenarios/circle.json");
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  const json path = body_of(call("POST", "/api/scenarios/reference?points=11", text));
  ASSERT_EQ(path["t"].size(), 11u);
  EXPECT_DOUBLE_EQ(path["t"][10].get<double>(), 5.0);
  // A circle of radius V/ω = 5 m from the origin heading +x: centre (0, 5).
  for (std::size_t k = 0; k < 11; ++k)
    EXPECT_NEAR(std::hypot(path["x"][k].get<double>(), path["y"][k].get<double>() - 5.0), 5.0, 1e-9);
  EXPECT_EQ(call("POST", "/api/scenarios/reference?points=1", text).status, 400);
  EXPECT_EQ(call("POST", "/api/scenarios/reference?points=x", text).status, 400);
  EXPECT_EQ(call("POST", "/api/scenarios/reference?every=2", text).status, 400);
}

}  // namespace
}  // namespace testbed::server
