// A second testbed-server started where one already runs (issue 12.15a): it names the
// socket it could not bind (UDP or HTTP), the address and port, and the likely cause,
// exits 1, and leaves the first server's experiment in the store alone.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "db/store.h"
#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

using namespace std::chrono_literals;

// Starts a second server with `ports` (--udp-port U --http-port H) on the store `db`;
// returns its exit code and stderr.
std::pair<int, std::string> second_server(Testbed& tb, const std::string& tag,
                                          const std::vector<std::string>& ports,
                                          const std::string& db) {
  std::vector<std::string> argv = {bin("testbed-server"), "--db", db};
  argv.insert(argv.end(), ports.begin(), ports.end());
  Process p(argv, tb.dir(), tag);
  const int code = p.wait_exit(20s);  // a hang guard: it exits at once
  return {code, p.err()};
}

TEST(SecondServer, OnTheSameUdpPortSaysWhichSocketAndExitsOne) {
  Testbed tb("second_server_udp");
  tb.start_server();
  const std::string port = std::to_string(tb.udp_port());
  const auto [code, err] = second_server(tb, "second", {"--udp-port", port, "--http-port", "0"},
                                         (tb.dir() / "other.db").string());
  EXPECT_EQ(code, 1) << err;
  EXPECT_NE(err.find("testbed-server: cannot bind the UDP socket to 127.0.0.1:" + port +
                     ": Address already in use (probably another testbed-server: stop it, or "
                     "give this one another --udp-port; 0 picks a free port)\n"),
            std::string::npos)
      << err;
  EXPECT_TRUE(tb.server().running());
  EXPECT_EQ(tb.get("/api/robots").status, 200);
}

TEST(SecondServer, OnTheSameHttpPortSaysWhichSocketAndExitsOne) {
  Testbed tb("second_server_http");
  tb.start_server();
  const std::string port = std::to_string(tb.http_port());
  const auto [code, err] = second_server(tb, "second", {"--udp-port", "0", "--http-port", port},
                                         (tb.dir() / "other.db").string());
  EXPECT_EQ(code, 1) << err;
  EXPECT_NE(err.find("testbed-server: cannot bind the HTTP socket to 127.0.0.1:" + port +
                     ": Address already in use (probably another testbed-server: stop it, or "
                     "give this one another --http-port; 0 picks a free port)\n"),
            std::string::npos)
      << err;
  EXPECT_TRUE(tb.server().running());
  EXPECT_EQ(tb.get("/api/robots").status, 200);
}

TEST(SecondServer, OnTheSameStoreDoesNotAbortTheFirstsExperiment) {
  Testbed tb("second_server_store");
  // The experiment is created and waits for its daemons (none come): status "created".
  tb.start_server({"--run", source("scenarios/circle_pentagon.json")});
  const std::string db = (tb.dir() / "testbed.db").string();
  ASSERT_TRUE(eventually([&] { return tb.get("/api/experiments/1").status == 200; }));
  const auto [code, err] = second_server(
      tb, "second", {"--udp-port", std::to_string(tb.udp_port()), "--http-port", "0"}, db);
  EXPECT_EQ(code, 1) << err;
  EXPECT_EQ(err.find("marked aborted"), std::string::npos) << err;
  db::Store store = db::Store::open(db, db::Store::Mode::kReadOnly);
  const auto e = store.experiment(1);
  ASSERT_TRUE(e);
  EXPECT_EQ(e->status, "created");
  for (const auto& ev : store.events(1)) EXPECT_NE(ev.kind, "aborted");
}

}  // namespace
}  // namespace testbed::it
