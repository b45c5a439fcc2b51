// Tests server/access_policy.*: the token and Origin rules, on the server's real routes
// (live API, store, scenarios) through the Router without sockets. Peers are addresses
// in HttpRequest::remote only: nothing is sent anywhere but 127.0.0.1.
#include "server/access_policy.h"

#include <gtest/gtest.h>

#include <boost/asio/thread_pool.hpp>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>

#include "db/store.h"
#include "db/writer.h"
#include "server/api.h"
#include "server/hub.h"
#include "server/scenario_api.h"
#include "server/store_api.h"
#include "tests/server/http_test_client.h"

namespace testbed::server {
namespace {

using namespace test;
namespace fs = std::filesystem;

const std::string kToken(64, 'c');
const std::string kLoopback = "127.0.0.1:40000";
const std::string kOther = "192.0.2.7:40000";  // TEST-NET-1: never contacted

std::string circle_pentagon() {
  std::ifstream in(std::string(TESTBED_SOURCE_DIR) + "/scenarios/circle_pentagon.json");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

using Headers = std::map<std::string, std::string>;
Headers bearer(const std::string& token) { return {{"authorization", "Bearer " + token}}; }

class AccessPolicyRoutes : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("access_policy_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "scenarios");
    std::ofstream(dir_ / "scenarios" / "circle.json") << circle_pentagon();
    db_ = (dir_ / "testbed.db").string();
    catalog_.emplace(db::Store::open(db_));
    writer_.emplace(db_);
    hub_.emplace(io_, HubConfig{.udp = {asio::ip::make_address("127.0.0.1"), 0},
                                .verbose = false,
                                .store = &*writer_,
                                .catalog = &*catalog_});
    add_api_routes(router_, *hub_);
    store_api_.emplace(StoreApi{io_, pool_, db_, *writer_, *hub_});
    add_store_routes(router_, *store_api_);
    add_scenario_routes(router_, dir_ / "scenarios");
    router_.guard(route_guard(std::make_shared<const AccessPolicy>(
        AccessConfig{kToken, "/somewhere/testbed.token", {}})));
  }
  void TearDown() override {
    pool_.join();
    hub_.reset();
    writer_.reset();
    fs::remove_all(dir_);
  }

  // Dispatches like the server does and runs the io_context (this thread) until the reply.
  HttpResponse call(const std::string& method, const std::string& target, const std::string& body = "",
                    const Headers& headers = {}, const std::string& remote = kLoopback) {
    HttpRequest r = request(method, target);
    r.body = body;
    r.headers = headers;
    r.remote = remote;
    std::mutex mutex;
    std::optional<HttpResponse> got;
    router_.dispatch_async(std::move(r), [&](HttpResponse response) {
      const std::lock_guard lock(mutex);
      got = std::move(response);
    });
    const auto deadline = std::chrono::steady_clock::now() + kHangGuard;
    for (;;) {
      {
        const std::lock_guard lock(mutex);
        if (got) return *got;
      }
      if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error(method + " " + target + ": no reply");
      io_.restart();
      io_.run_for(2ms);
    }
  }
  HttpResponse authorized(const std::string& method, const std::string& target, const std::string& body = "") {
    return call(method, target, body, bearer(kToken));
  }

  static void expect_401(const HttpResponse& r, const std::string& what) {
    EXPECT_EQ(r.status, 401) << what << ": " << r.body;
    const json body = json::parse(r.body, nullptr, false);
    ASSERT_TRUE(body.is_object()) << what << ": " << r.body;
    EXPECT_TRUE(body["error"].is_string()) << what;
    bool challenge = false;
    for (const auto& [name, value] : r.headers)
      challenge = challenge || (name == "WWW-Authenticate" && value.starts_with("Bearer"));
    EXPECT_TRUE(challenge) << what << ": no WWW-Authenticate: Bearer";
  }

  // A concrete target for a route pattern.
  static std::string target_of(const std::string& pattern) {
    std::string t = pattern;
    for (const auto& [capture, value] : {std::pair{"{id}", "1"}, std::pair{"{name}", "circle"}})
      if (const auto at = t.find(capture); at != std::string::npos) t.replace(at, std::string(capture).size(), value);
    return t;
  }

  std::int64_t stored_experiments() {
    writer_->flush();
    return catalog_->count_experiments();
  }

  fs::path dir_;
  std::string db_;
  asio::io_context io_;
  asio::thread_pool pool_{1};
  std::optional<db::Store> catalog_;
  std::optional<db::Writer> writer_;
  std::optional<Hub> hub_;
  std::optional<StoreApi> store_api_;
  Router router_;
};

TEST_F(AccessPolicyRoutes, CreateWithoutTheTokenIs401AndCreatesNothing) {
  expect_401(call("POST", "/api/experiments", circle_pentagon()), "no token");
  expect_401(call("POST", "/api/experiments", circle_pentagon(), bearer(std::string(64, 'd'))), "wrong token");
  expect_401(call("POST", "/api/experiments", circle_pentagon(), {{"authorization", kToken}}), "no scheme");
  expect_401(call("POST", "/api/experiments", circle_pentagon(), {{"authorization", "Basic " + kToken}}), "Basic");
  EXPECT_TRUE(hub_->current_experiment().is_null());
  EXPECT_EQ(stored_experiments(), 0);
  const HttpResponse created = authorized("POST", "/api/experiments", circle_pentagon());
  EXPECT_EQ(created.status, 201) << created.body;
  EXPECT_EQ(hub_->current_experiment()["id"], 1);
  EXPECT_EQ(stored_experiments(), 1);
}

TEST_F(AccessPolicyRoutes, StartStopAndNotesWithoutTheTokenAre401AndChangeNothing) {
  ASSERT_EQ(authorized("POST", "/api/experiments", circle_pentagon()).status, 201);
  expect_401(call("POST", "/api/experiments/1/start"), "start");
  EXPECT_EQ(hub_->experiment(1).body["status"], "created");
  expect_401(call("POST", "/api/experiments/1/stop"), "stop");
  EXPECT_EQ(hub_->experiment(1).body["status"], "created");
  expect_401(call("PATCH", "/api/experiments/1", R"({"notes": "sneaky"})"), "notes");
  writer_->flush();
  EXPECT_EQ(catalog_->experiment(1)->notes, "");
  // With the token the handlers run.
  const HttpResponse notes = authorized("PATCH", "/api/experiments/1", R"({"notes": "dusty floor"})");
  EXPECT_EQ(notes.status, 200) << notes.body;
  EXPECT_EQ(body_of(notes)["notes"], "dusty floor");
  const HttpResponse stop = authorized("POST", "/api/experiments/1/stop");
  EXPECT_EQ(stop.status, 200) << stop.body;
  EXPECT_EQ(hub_->experiment(1).body["status"], "stopped");
}

TEST_F(AccessPolicyRoutes, EveryChangingRouteNeedsTheTokenButEstopAndThePreviews) {
  std::size_t guarded = 0;
  for (const auto& route : router_.routes()) {
    if (route.method == "GET") continue;
    const std::string what = route.method + " " + route.pattern;
    const HttpResponse r = call(route.method, target_of(route.pattern), "{}");
    if (AccessPolicy::always_open(route.method, route.pattern) || AccessPolicy::is_read(route.method, route.pattern)) {
      EXPECT_NE(r.status, 401) << what << " is open on loopback: " << r.body;
    } else {
      expect_401(r, what);
      ++guarded;
    }
  }
  EXPECT_EQ(guarded, 4u);  // create, start, stop, PATCH notes and tags
  EXPECT_TRUE(hub_->current_experiment().is_null());
  EXPECT_EQ(stored_experiments(), 0);
}

TEST_F(AccessPolicyRoutes, EstopNeedsNoTokenFromAnyPeer) {
  EXPECT_EQ(call("POST", "/api/estop").status, 200);
  EXPECT_EQ(call("POST", "/api/estop", "", {}, kOther).status, 200);
  EXPECT_EQ(call("POST", "/api/estop", "", bearer("wrong-wrong-wrong-wrong-wrong-wrong")).status, 200);
}

TEST_F(AccessPolicyRoutes, ReadsAreOpenOnLoopbackEvenWithAStaleToken) {
  EXPECT_EQ(call("GET", "/api/robots").status, 200);
  EXPECT_EQ(call("GET", "/api/experiments").status, 200);
  EXPECT_EQ(call("GET", "/api/scenarios").status, 200);
  EXPECT_EQ(call("GET", "/api/robots", "", {}, "[::1]:40000").status, 200);
  EXPECT_EQ(call("GET", "/api/robots", "", {}, "[::ffff:127.0.0.1]:40000").status, 200);
  EXPECT_EQ(call("GET", "/api/robots", "", bearer(std::string(64, 'd'))).status, 200);
  EXPECT_EQ(call("POST", "/api/scenarios/check", circle_pentagon()).status, 200);
  EXPECT_EQ(call("POST", "/api/scenarios/reference", circle_pentagon()).status, 200);
  EXPECT_TRUE(hub_->current_experiment().is_null());
}

TEST_F(AccessPolicyRoutes, OtherPeersNeedTheTokenEvenToRead) {
  for (const auto& route : router_.routes()) {
    if (AccessPolicy::always_open(route.method, route.pattern)) continue;
    expect_401(call(route.method, target_of(route.pattern), "{}", {}, kOther), route.method + " " + route.pattern);
  }
  const HttpResponse r = call("GET", "/api/robots", "", {}, kOther);
  EXPECT_FALSE(json::parse(r.body).contains("token_file")) << "where the token is, told only on loopback";
  EXPECT_EQ(call("GET", "/api/robots", "", bearer(kToken), kOther).status, 200);
  expect_401(call("GET", "/api/robots", "", {}, ""), "an unknown peer counts as another machine");
  expect_401(call("GET", "/api/robots", "", {}, "10.0.0.1:1"), "a private address is not loopback");
}

TEST_F(AccessPolicyRoutes, RefusalOnLoopbackSaysWhereTheTokenIs) {
  const json body = body_of(call("POST", "/api/experiments", circle_pentagon()));
  EXPECT_EQ(body["token_file"], "/somewhere/testbed.token");
  EXPECT_NE(body["error"].get<std::string>().find("Authorization: Bearer"), std::string::npos);
}

TEST_F(AccessPolicyRoutes, RoutingErrorsComeFirstAndStayAsTheyWere) {
  EXPECT_EQ(call("DELETE", "/api/experiments/1").status, 405);
  EXPECT_EQ(call("POST", "/api/nowhere").status, 404);
}

// ---- the policy alone ---------------------------------------------------------------------

const tcp::endpoint kLocal{asio::ip::make_address("127.0.0.1"), 8080};

HttpRequest upgrade(const std::string& remote, const Headers& headers, const std::string& token = "") {
  HttpRequest r;
  r.method = "GET";
  r.target = "/ws";
  r.remote = remote;
  r.headers = headers;
  if (!token.empty()) r.query["token"] = token;
  return r;
}

TEST(AccessPolicyOrigin, OwnAddressesAtTheServersPortAndGivenOrigins) {
  const AccessPolicy policy({kToken, "", {"http://Lab-PC:9000/"}});
  for (const char* o : {"http://127.0.0.1:8080", "http://localhost:8080", "http://[::1]:8080",
                        "HTTP://LOCALHOST:8080/", "http://lab-pc:9000"})
    EXPECT_TRUE(policy.origin_allowed(o, kLocal)) << o;
  for (const char* o : {"http://evil.example", "http://127.0.0.1:9999", "https://127.0.0.1:8080",
                        "http://localhost.evil.example:8080", "null", "", "http://lab-pc:9001"})
    EXPECT_FALSE(policy.origin_allowed(o, kLocal)) << o;
  const tcp::endpoint lan{asio::ip::make_address("192.0.2.10"), 8080};
  EXPECT_TRUE(policy.origin_allowed("http://192.0.2.10:8080", lan));
  EXPECT_FALSE(policy.origin_allowed("http://192.0.2.11:8080", lan));
}

TEST(AccessPolicyOrigin, UpgradeFromABadOriginIs403AndWithoutOriginIsAllowed) {
  const AccessPolicy policy({kToken, "", {}});
  EXPECT_FALSE(policy.check_upgrade(upgrade(kLoopback, {}), kLocal));
  EXPECT_FALSE(policy.check_upgrade(upgrade(kLoopback, {{"origin", "http://127.0.0.1:8080"}}), kLocal));
  const auto refused = policy.check_upgrade(upgrade(kLoopback, {{"origin", "http://evil.example"}}), kLocal);
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 403);
  EXPECT_NE(body_of(*refused)["error"].get<std::string>().find("evil.example"), std::string::npos);
  // The token does not make a foreign page's origin acceptable.
  const auto with_token = policy.check_upgrade(
      upgrade(kLoopback, {{"origin", "http://evil.example"}, {"authorization", "Bearer " + kToken}}), kLocal);
  ASSERT_TRUE(with_token);
  EXPECT_EQ(with_token->status, 403);
}

TEST(AccessPolicyOrigin, UpgradeFromAnotherMachineNeedsTheTokenInQueryOrHeader) {
  const AccessPolicy policy({kToken, "", {}});
  const auto none = policy.check_upgrade(upgrade(kOther, {}), kLocal);
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 401);
  EXPECT_FALSE(policy.check_upgrade(upgrade(kOther, {}, kToken), kLocal));
  EXPECT_FALSE(policy.check_upgrade(upgrade(kOther, {{"authorization", "Bearer " + kToken}}), kLocal));
  const auto wrong = policy.check_upgrade(upgrade(kOther, {}, std::string(64, 'd')), kLocal);
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 401);
}

TEST(AccessPolicyConfig, RefusesAShortTokenAndAMalformedOrigin) {
  EXPECT_THROW(AccessPolicy({"short", "", {}}), std::invalid_argument);
  EXPECT_THROW(AccessPolicy({kToken, "", {"lab-pc:8080"}}), std::invalid_argument);
  EXPECT_THROW(AccessPolicy({kToken, "", {"http://lab-pc:8080/dashboard"}}), std::invalid_argument);
}

TEST(LoopbackPeer, AddressesAsTheSessionWritesThem) {
  EXPECT_TRUE(is_loopback_peer("127.0.0.1:5555"));
  EXPECT_TRUE(is_loopback_peer("127.8.9.1:5555"));
  EXPECT_TRUE(is_loopback_peer("[::1]:80"));
  EXPECT_TRUE(is_loopback_peer("[::ffff:127.0.0.1]:80"));
  EXPECT_FALSE(is_loopback_peer("192.0.2.7:5555"));
  EXPECT_FALSE(is_loopback_peer("[::ffff:192.0.2.7]:80"));
  EXPECT_FALSE(is_loopback_peer(""));
  EXPECT_FALSE(is_loopback_peer("[::1"));
  EXPECT_FALSE(is_loopback_peer("localhost:80"));
}

}  // namespace
}  // namespace testbed::server
