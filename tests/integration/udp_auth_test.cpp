// Authenticated UDP end to end (issue 6 §4): testbed-server and four testbed-robot
// daemons with the same --key run the circle pentagon at time scale 10, while a raw
// socket on loopback sends forged (another key), unsigned, stale, malformed and replayed
// datagrams to the server and to the daemons: STOP and ESTOP to the daemons, STATEs
// claiming a robot's id to the server. Two daemons reach the server through
// testbed-netem duplicating every datagram both ways, so the replays come from the right
// address too. The experiment runs as a clean one does, and the counters show every
// reason. A daemon without the key is never welcomed; a non-loopback --bind without a key
// and a key file others can read are refused.
#include "protocol/auth.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <boost/asio/ip/udp.hpp>
#include <cstdint>
#include <fstream>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include "protocol/clock.h"
#include "protocol/messages.h"
#include "tests/integration/faults.h"

namespace testbed::it {
namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace std::chrono_literals;
using Bytes = std::vector<std::uint8_t>;

constexpr double kScale = 10;
const std::string kKeyText = "3f1e0a5b9c2d7e8f00112233445566778899aabbccddeeff0102030405060708";

std::string write_key(Testbed& tb, const std::string& name, const std::string& text, mode_t mode) {
  const fs::path p = tb.dir() / name;
  std::ofstream(p) << text << "\n";
  ::chmod(p.c_str(), mode);
  return p.string();
}

protocol::AuthKey key_of(const std::string& s) { return {Bytes(s.begin(), s.end())}; }

// One datagram as a sender would make it: unsigned, or signed with `key` at wall time
// `wall` (now by default).
Bytes datagram(const protocol::Message& m, std::uint32_t sender, std::uint32_t seq,
               const protocol::AuthKey* key, std::int64_t wall = protocol::wall_ns()) {
  Bytes buf(protocol::kMaxDatagram);
  protocol::Header h;
  h.sender = sender;
  h.seq = seq;
  h.send_time_ns = protocol::monotonic_ns();
  std::size_t n = protocol::encode(h, m, buf);
  if (key) n = protocol::DatagramSigner(*key).sign(buf, n, wall);
  buf.resize(n);
  return buf;
}

// A STATE that would move the robot far away if anyone took it.
protocol::State bogus_state() {
  protocol::State s;
  s.experiment = 1;
  s.t = 1;
  s.mode = protocol::Mode::kRunning;
  s.x = s.true_x = 500;
  s.y = s.true_y = -500;
  s.has_true_pose = 1;
  return s;
}

// The daemon's authentication counters from its exit line ("...; auth (key) ok N ...").
std::map<std::string, long> daemon_auth(const std::string& err) {
  std::map<std::string, long> out;
  const auto at = err.rfind("; auth (");
  if (at == std::string::npos) return out;
  const std::string line = err.substr(at, err.find('\n', at) - at);
  const std::regex pair(R"(([a-z_]+) (\d+))");
  for (std::sregex_iterator it(line.begin(), line.end(), pair), end; it != end; ++it)
    out[(*it)[1]] = std::stol((*it)[2]);
  return out;
}

unsigned short joined_port(Testbed& tb, const std::string& agent) {
  std::smatch m;
  const std::string err = tb.server().err();
  const std::regex re(agent + " joined \\{\"endpoint\":\"127\\.0\\.0\\.1:(\\d+)\"");
      return std::regex_search(err, m, re)
      ? static_cast<unsigned short>(std::stoi(m[1]))
      : 0;
}

TEST(AuthUdp, ForgedReplayedAndUnsignedDatagramsHaveNoEffectOnARunningExperiment) {
  Testbed tb("auth_attack");
  const std::string key_file = write_key(tb, "lab.key", kKeyText, 0600);
  const protocol::AuthKey key = key_of(kKeyText), wrong = key_of(std::string(64, 'w'));
  const double duration = 40;
  tb.start_server({"--time-scale", std::to_string(kScale), "--key", key_file, "--run",
                   tb.write_scenario("p.json", pentagon(duration))});
  Netem netem(tb, {"--seed", "4", "--duplicate", "100"});
  std::map<std::string, Process*> d;
  for (const auto& a : kPentagon)
    d[a] = &tb.start_daemon(a, {"--key", key_file}, a == "a3" || a == "a4" ? netem.port() : 0);

  ASSERT_TRUE(eventually(
      [&] {
        const json e = tb.get("/api/experiments/1").body;
        return e["status"] == "running" && e["t"].get<double>() >= 8.0;
      },
      60s))
      << tb.server().err();
  const json robots = tb.get("/api/robots").body;
  const std::uint32_t a1_id = robot(robots, "a1")["id"];
  const udp::endpoint server(asio::ip::make_address("127.0.0.1"), tb.udp_port());
  const udp::endpoint a1(asio::ip::make_address("127.0.0.1"), joined_port(tb, "a1"));
  const udp::endpoint a2(asio::ip::make_address("127.0.0.1"), joined_port(tb, "a2"));
  ASSERT_NE(a1.port(), 0) << tb.server().err();
  ASSERT_NE(a2.port(), 0) << tb.server().err();

  asio::io_context io;
  udp::socket raw(io, udp::endpoint(asio::ip::make_address("127.0.0.1"), 0));
  auto send = [&](const Bytes& b, const udp::endpoint& to) { raw.send_to(asio::buffer(b), to); };
  // Sequence numbers far ahead, so that a command taken would pass the daemon's own
  // stale/duplicate filter.
  std::uint32_t seq = 1'000'000'000;
  const int rounds = 20;
  const double t_attack = experiment_t(tb);
  for (int i = 0; i < rounds; ++i) {
    for (const udp::endpoint& daemon : {a1, a2}) {
      // (a) forged: a valid layout signed with another key.
      send(datagram(protocol::Estop{}, protocol::kServerId, ++seq, &wrong), daemon);
      send(datagram(protocol::Stop{1}, protocol::kServerId, ++seq, &wrong), daemon);
      // (c) unsigned.
      send(datagram(protocol::Estop{}, protocol::kServerId, ++seq, nullptr), daemon);
      send(datagram(protocol::Stop{1}, protocol::kServerId, ++seq, nullptr), daemon);
      // Signed with the key but 10 s old.
      send(datagram(protocol::Estop{}, protocol::kServerId, ++seq, &key,
                    protocol::wall_ns() - 10'000'000'000),
           daemon);
      // (b) signed with the key: taken by authentication once (and dropped as not from
      // the server's address), then the same bytes again are a replay.
      const Bytes estop = datagram(protocol::Estop{}, protocol::kServerId, ++seq, &key);
      send(estop, daemon);
      send(estop, daemon);
    }
    send(datagram(bogus_state(), a1_id, ++seq, &wrong), server);
    send(datagram(bogus_state(), a1_id, ++seq, nullptr), server);
    send(datagram(bogus_state(), a1_id, ++seq, &key, protocol::wall_ns() + 10'000'000'000), server);
    const Bytes state = datagram(bogus_state(), a1_id, ++seq, &key);
    send(state, server);
    send(state, server);
    Bytes cut = state;  // signed flag, trailer cut short
    cut.resize(cut.size() - 20);
    send(cut, server);
    std::this_thread::sleep_for(20ms);  // spread over about 4 s of experiment time
  }
  const double t_attack_end = experiment_t(tb);

  ASSERT_TRUE(eventually(
      [&] { return tb.get("/api/experiments/1").body["status"] != "running"; },
      std::chrono::milliseconds(static_cast<int>(duration / kScale * 1000) + 30000), 50ms));
  const json e = tb.get("/api/experiments/1").body;
  EXPECT_EQ(e["status"], "finished") << e.dump();

  // The outcome is a clean run's: every agent following through the attack and to the
  // end, |e| converged as in LiveExperiment (< 0.01 m after 30 s), nothing moved by the
  // forged STATEs.
  for (const auto& a : kPentagon) {
    const auto all = samples(tb, 1, a, t_attack - 1, duration - 0.5);
    ASSERT_GT(all.size(), 100u) << a;
    int following = 0;
    for (const auto& s : all) {
      following += s.mode == "running" || s.mode == "holding";  // holding: a late input
      EXPECT_LT(std::abs(s.x), 10.0) << a << " at t = " << s.t;
    }
    EXPECT_EQ(following, static_cast<int>(all.size())) << a << ": not following all through";
    EXPECT_LT(max_error(samples(tb, 1, a, 31, duration - 0.5)), 0.01) << a;
  }
  const json evs = events(tb, 1);
  for (const auto& a : kPentagon) {
    const auto kinds = agent_events(evs, a);
    EXPECT_FALSE(has(kinds, "mode estopped")) << a << ": " << joined(kinds);
    for (const auto& ev : evs)
      if (ev["agent"] == a && ev["kind"] == "mode" && ev["detail"]["mode"] == "stopped") {
        EXPECT_GE(ev["t"].get<double>(), duration - 0.5)
            << a << " stopped early: " << joined(kinds);
      }
  }

  // The server's counters: every kind of bad datagram, and netem's copies as replays.
  const json udp_report = tb.get("/api/udp").body;
  std::printf("server /api/udp: %s\n", udp_report.dump().c_str());
  std::printf("attack over t = %.2f..%.2f s of experiment time\n", t_attack, t_attack_end);
  const json& auth = udp_report["auth"];
  EXPECT_TRUE(udp_report["key"].get<bool>());
  EXPECT_GE(auth["bad_tag"].get<int>(), rounds);
  EXPECT_GE(auth["unsigned"].get<int>(), rounds);
  EXPECT_GE(auth["stale"].get<int>(), rounds);
  EXPECT_GE(auth["malformed"].get<int>(), rounds);
  EXPECT_GE(auth["replayed"].get<int>(), rounds + 100);  // ours, and netem's duplicates
  EXPECT_GT(auth["ok"].get<int>(), 1000);
  EXPECT_EQ(auth["no_key"], 0);
  EXPECT_EQ(auth["cache_full"], 0);
  // The signed STATEs from the raw socket passed authentication and were then refused by
  // the hub: not from a1's address.
  EXPECT_GE(udp_report["rejected_datagrams"].get<int>(), rounds);
  // No link saw a copy: netem's replays from a3's and a4's own addresses were dropped
  // before the registry (without a key it counts them as duplicates, ImpairedLink.*).
  for (const auto& r : tb.get("/api/robots").body)
    EXPECT_EQ(r["duplicate_datagrams"], 0) << r["name"];

  // The daemons' counters, from their exit lines.
  for (const auto& a : kPentagon) {
    d[a]->signal(SIGTERM);
    EXPECT_EQ(d[a]->wait_exit(), 0) << d[a]->err();
    const auto c = daemon_auth(d[a]->err());
    std::string line;
    for (const auto& [k, v] : c) line += " " + k + " " + std::to_string(v);
    std::printf("daemon %s auth:%s\n", a.c_str(), line.c_str());
    ASSERT_FALSE(c.empty()) << d[a]->err();
    EXPECT_GT(c.at("ok"), 100) << a;
    if (a == "a1" || a == "a2") {
      EXPECT_EQ(c.at("bad_tag"), 2 * rounds) << a;
      EXPECT_EQ(c.at("unsigned"), 2 * rounds) << a;
      EXPECT_EQ(c.at("stale"), rounds) << a;
      EXPECT_EQ(c.at("replayed"), rounds) << a;
    } else {
      EXPECT_GT(c.at("replayed"), 100) << a << ": netem's copies";
      EXPECT_EQ(c.at("bad_tag"), 0) << a;
    }
    EXPECT_EQ(c.at("no_key"), 0) << a;
  }
}

TEST(AuthUdp, ADaemonWithoutTheKeyIsNeverWelcomedAndTheServerCountsItUnsigned) {
  Testbed tb("auth_nokey_daemon");
  tb.start_server({"--key", write_key(tb, "lab.key", kKeyText, 0600)});
  Process& daemon = tb.start_daemon("a1");
  ASSERT_TRUE(
      eventually([&] { return tb.get("/api/udp").body["auth"]["unsigned"].get<int>() >= 10; }, 20s))
      << tb.server().err();
  EXPECT_TRUE(tb.get("/api/robots").body.empty());
  EXPECT_NE(tb.server().err().find("an unsigned datagram from 127.0.0.1:"), std::string::npos)
      << tb.server().err();
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait_exit(), 0);
  EXPECT_EQ(daemon.err().find("welcomed"), std::string::npos) << daemon.err();
  EXPECT_EQ(tb.get("/api/udp").body["auth"]["ok"], 0);
}

TEST(AuthUdp, AServerWithoutTheKeyDropsSignedDatagramsAndSaysSo) {
  Testbed tb("auth_nokey_server");
  tb.start_server();
  Process& daemon = tb.start_daemon("a1", {"--key", write_key(tb, "lab.key", kKeyText, 0600)});
  ASSERT_TRUE(
      eventually([&] { return tb.get("/api/udp").body["auth"]["no_key"].get<int>() >= 10; }, 20s))
      << tb.server().err();
  EXPECT_TRUE(tb.get("/api/robots").body.empty());
  EXPECT_FALSE(tb.get("/api/udp").body["key"].get<bool>());
  const std::string err = tb.server().err();
  const std::string said = "this server has no --key";
  EXPECT_NE(err.find(said), std::string::npos) << err;
  EXPECT_EQ(err.find(said), err.rfind(said)) << "said more than once:\n" << err;
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait_exit(), 0);
}

TEST(AuthUdp, ANonLoopbackBindWithoutAKeyAndAKeyFileOthersCanReadAreRefused) {
  Testbed tb("auth_refusals");
  const std::string db = (tb.dir() / "testbed.db").string();
  {
    Process p({bin("testbed-server"), "--bind", "0.0.0.0", "--udp-port", "0", "--http-port", "0",
               "--db", db},
              tb.dir(), "bind");
    EXPECT_EQ(p.wait_exit(), 2);
    EXPECT_NE(p.err().find("--bind 0.0.0.0: a non-loopback address needs --key FILE"),
              std::string::npos)
        << p.err();
  }
  const std::string open_key = write_key(tb, "open.key", kKeyText, 0644);
  {
    Process p({bin("testbed-server"), "--key", open_key, "--udp-port", "0", "--http-port", "0",
               "--db", db},
              tb.dir(), "server_open_key");
    EXPECT_EQ(p.wait_exit(), 2);
    EXPECT_NE(p.err().find("--key: key file " + open_key +
                           ": readable or writable by group or others (mode 0644)"),
              std::string::npos)
        << p.err();
  }
  {
    Process p({bin("testbed-robot"), "--name", "a1", "--server", "127.0.0.1:9", "--key", open_key},
              tb.dir(), "robot_open_key");
    EXPECT_EQ(p.wait_exit(), 2);
    EXPECT_NE(p.err().find("testbed-robot: --key: key file " + open_key + ": readable or writable"),
              std::string::npos)
        << p.err();
  }
  {
    const std::string short_key = write_key(tb, "short.key", "0123456789", 0600);
    Process p({bin("testbed-robot"), "--name", "a1", "--server", "127.0.0.1:9", "--key", short_key},
              tb.dir(), "robot_short_key");
    EXPECT_EQ(p.wait_exit(), 2);
    EXPECT_NE(p.err().find("too short: 10 bytes"), std::string::npos) << p.err();
  }
}

}  // namespace
}  // namespace testbed::it
