// E-STOP without HTTP (issue 12, item 5): testbed-estop through the server's UDP (signed
// with the lab key), straight to the daemons once the server is killed, and SIGUSR1 to the
// server; each time every daemon of a running pentagon ends up estopped.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cstdio>
#include <map>
#include <regex>

#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

const std::vector<std::string> kAgents = {"a1", "a2", "a3", "a4"};

json pentagon(double duration) {
  json j = load_json(source("scenarios/circle_pentagon.json"));
  j["control_rate"] = 100;
  j["log_rate"] = 50;
  j["duration"] = duration;
  return j;
}

std::string write_key(Testbed& tb) {
  const fs::path p = tb.dir() / "lab.key";
  std::ofstream(p) << "3f1e0a5b9c2d7e8f00112233445566778899aabbccddeeff0102030405060708\n";
  ::chmod(p.c_str(), 0600);
  return p.string();
}

bool all_estopped(Testbed& tb) {
  const json robots = tb.get("/api/robots").body;
  for (const auto& a : kAgents) {
    const json r = robot(robots, a);
    if (r.is_null() || r["state"].is_null() || r["state"]["mode"] != "estopped") return false;
  }
  return true;
}

void start_pentagon(Testbed& tb, const std::vector<std::string>& server_args,
                    const std::vector<std::string>& daemon_args) {
  const std::string file = tb.write_scenario("pentagon.json", pentagon(600));
  std::vector<std::string> args = server_args;
  args.insert(args.end(), {"--run", file});
  tb.start_server(args);
  for (const auto& a : kAgents) tb.start_daemon(a, daemon_args);
  ASSERT_TRUE(
      eventually([&] { return tb.get("/api/experiments/1").body["status"] == "running"; }, 30s))
      << tb.server().err();
  // Moving: an estop later is a change.
  ASSERT_TRUE(
      eventually([&] { return tb.get("/api/experiments/1").body["t"].get<double>() > 2.0; }, 30s));
}

// Runs testbed-estop to its exit (hang guard); returns its exit code, `out` and `err` its output.
int run_estop(Testbed& tb, const std::vector<std::string>& args, std::string& out, std::string& err,
              const std::string& tag) {
  std::vector<std::string> argv = {bin("testbed-estop")};
  argv.insert(argv.end(), args.begin(), args.end());
  Process p(argv, tb.dir(), tag);
  const int code = p.wait_exit(20s);
  out = p.out();
  err = p.err();
  return code;
}

double reported_ms(const std::string& out) {
  std::smatch m;
  if (!std::regex_search(out, m, std::regex(R"(\((\d+) ms\))"))) return -1;
  return std::stod(m[1]);
}

TEST(EstopCommand, ThroughTheServerSignedWithTheLabKeyEveryDaemonIsEstopped) {
  Testbed tb("estop_server");
  const std::string key = write_key(tb);
  start_pentagon(tb, {"--key", key}, {"--key", key});
  const std::string server = "127.0.0.1:" + std::to_string(tb.udp_port());

  // Unsigned, to a lab with a key: dropped, and the command says so and fails.
  std::string out, err;
  EXPECT_EQ(run_estop(tb, {"--server", server, "--timeout", "0.5"}, out, err, "estop_unsigned"), 1)
      << out << err;
  EXPECT_NE(err.find("no answer"), std::string::npos) << err;
  EXPECT_NE(err.find("--key"), std::string::npos) << err;
  EXPECT_EQ(tb.get("/api/experiments/1").body["status"], "running");

  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(run_estop(tb, {"--server", server, "--key", key}, out, err, "estop_signed"), 0)
      << out << err;
  const double command_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_NE(out.find("4 of 4 robots acknowledged"), std::string::npos) << out;
  EXPECT_NE(out.find("4 robots estopped"), std::string::npos) << out;
  ASSERT_TRUE(eventually([&] { return all_estopped(tb); }, 10s)) << tb.get("/api/robots").text;
  const json e = tb.get("/api/experiments/1").body;
  EXPECT_EQ(e["status"], "stopped");
  EXPECT_EQ(e["stop_reason"], "estop");
  std::printf(
      "testbed-estop --server (signed): every ESTOP acknowledged %.0f ms after sending; "
      "command ran %.0f ms (process start included)\n",
      reported_ms(out), command_ms);
}

TEST(EstopCommand, WithTheServerKilledTheDaemonsStopOnADirectEstop) {
  Testbed tb("estop_direct");
  // Each daemon at a port of its own (--port); found free by binding port 0 first.
  std::vector<std::string> ports;
  {
    boost::asio::io_context io;
    std::vector<std::unique_ptr<boost::asio::ip::udp::socket>> probes;
    for (std::size_t i = 0; i < kAgents.size(); ++i) {
      probes.push_back(std::make_unique<boost::asio::ip::udp::socket>(
          io, boost::asio::ip::udp::endpoint(boost::asio::ip::make_address("127.0.0.1"), 0)));
      ports.push_back(std::to_string(probes.back()->local_endpoint().port()));
    }
  }
  const std::string file = tb.write_scenario("pentagon.json", pentagon(600));
  tb.start_server({"--run", file});
  for (std::size_t i = 0; i < kAgents.size(); ++i)
    tb.start_daemon(kAgents[i], {"--port", ports[i]});
  ASSERT_TRUE(
      eventually([&] { return tb.get("/api/experiments/1").body["status"] == "running"; }, 30s))
      << tb.server().err();
  for (std::size_t i = 0; i < kAgents.size(); ++i)
    EXPECT_NE(tb.daemons()[i]->err().find("UDP port " + ports[i]), std::string::npos)
        << tb.daemons()[i]->err();
  ASSERT_TRUE(
      eventually([&] { return tb.get("/api/experiments/1").body["t"].get<double>() > 2.0; }, 30s));

  tb.server().kill_now();
  std::string list;
  for (const auto& p : ports) list += (list.empty() ? "" : ",") + ("127.0.0.1:" + p);
  std::string out, err;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(run_estop(tb, {"--robot", list}, out, err, "estop_direct"), 0) << out << err;
  const double command_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_NE(out.find("4 robots estopped"), std::string::npos) << out;
  for (auto& d : tb.daemons())
    EXPECT_TRUE(eventually(
        [&] { return d->err().find("mode estopped (estop)") != std::string::npos; }, 10s))
        << d->err();
  std::printf(
      "testbed-estop --robot x4, server killed: first ACK %.0f ms after sending; command ran %.0f "
      "ms\n",
      reported_ms(out), command_ms);

  // Nothing there: no answer, a clear line, exit 1.
  EXPECT_EQ(run_estop(tb, {"--robot", "127.0.0.1:" + ports[0] + ",127.0.0.1:1", "--timeout", "0.5"},
                      out, err, "estop_nobody"),
            1);
  EXPECT_NE(err.find("robot 127.0.0.1:1: no answer"), std::string::npos) << err;
  std::string usage_err;
  EXPECT_EQ(run_estop(tb, {"--robot", "nowhere"}, out, usage_err, "estop_usage"), 2);
  EXPECT_NE(usage_err.find("--robot: expected HOST:PORT"), std::string::npos) << usage_err;
}

TEST(EstopCommand, Sigusr1EstopsEveryDaemonAndTheServerGoesOn) {
  Testbed tb("estop_signal");
  start_pentagon(tb, {}, {});
  tb.server().signal(SIGUSR1);
  ASSERT_TRUE(eventually([&] { return all_estopped(tb); }, 10s)) << tb.server().err();
  EXPECT_EQ(tb.get("/api/experiments/1").body["stop_reason"], "estop");
  EXPECT_TRUE(tb.server().running());
  EXPECT_NE(tb.server().err().find("\"source\":\"SIGUSR1\""), std::string::npos)
      << tb.server().err();
}

}  // namespace
}  // namespace testbed::it
