// Crashes lose nothing they need not (issue 6), at time scale 10. kill -9 of the server
// mid-experiment: every daemon stops its robot within stop_timeout + 0.5 s (seen by a
// stand-in that listens on the dead server's port and decodes what the daemons still
// report); after a restart the store is intact, the experiment aborted, its samples there
// up to about 100 ms before the kill. kill -9 of a daemon: the server marks it lost within
// 0.5 s, records it, applies the formation policy (both of them), and takes the daemon
// back when it restarts. (store_crash_test.cpp checks the store side at time scale 2.)
#include <gtest/gtest.h>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cmath>

#include "db/store.h"
#include "protocol/messages.h"
#include "tests/integration/faults.h"
#include "tests/integration/store_checks.h"

namespace testbed::it {
namespace {

using namespace std::chrono_literals;
namespace asio = boost::asio;

constexpr double kScale = 10;

// What the daemons send to a dead server's port, for `seconds` of wall time: per robot id
// the experiment time from which every STATE reported its robot stopped and at rest.
std::map<std::uint32_t, double> at_rest_from(unsigned short port, double seconds,
                                             std::size_t& states) {
  asio::io_context io;
  asio::ip::udp::socket sock(io,
                             asio::ip::udp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  sock.non_blocking(true);
  std::map<std::uint32_t, double> rest;  // −1: moving in its latest STATE
  std::array<std::uint8_t, 2048> buf{};
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    asio::ip::udp::endpoint from;
    boost::system::error_code ec;
    const std::size_t n = sock.receive_from(asio::buffer(buf), from, 0, ec);
    if (ec) {
      std::this_thread::sleep_for(1ms);
      continue;
    }
    const protocol::Decoded d = protocol::decode({buf.data(), n});
    const auto* s = d.ok() ? std::get_if<protocol::State>(&d.message) : nullptr;
    if (!s) continue;
    ++states;
    const bool still =
        s->mode == protocol::Mode::kStopped && std::abs(s->v) < 0.01 && std::abs(s->omega) < 0.01;
    auto [it, fresh] = rest.try_emplace(d.header.sender, -1.0);
    if (!still)
      it->second = -1;
    else if (it->second < 0)
      it->second = s->t;
  }
  return rest;
}

TEST(ServerKill, DaemonsStopTheirRobotsAndTheStoreKeepsTheAbortedRecord) {
  Testbed tb("crash_server");
  tb.start_server({"--time-scale", std::to_string(kScale), "--run",
                   tb.write_scenario("p.json", pentagon(600))});
  for (const auto& a : kPentagon) tb.start_daemon(a);
  ASSERT_TRUE(eventually([&] { return experiment_t(tb) > 15 && converged(tb, 0.05); }, 60s, 20ms))
      << tb.server().err();
  const json robots = tb.get("/api/robots").body;  // the newest STATE of each, just before
  const double t_kill = experiment_t(tb);
  tb.server().kill_now();  // SIGKILL

  // The daemons' own reports, to the dead server's address.
  std::size_t states = 0;
  const auto rest = at_rest_from(tb.udp_port(), 4 * kStopTimeout / kScale + 0.3, states);
  ASSERT_GT(states, 100u);
  std::printf("server killed at t = %.2f s; daemons' reports after: %zu\n", t_kill, states);
  for (const auto& r : robots) {
    const std::string name = r["name"];
    const auto it = rest.find(r["id"].get<std::uint32_t>());
    ASSERT_NE(it, rest.end()) << name << " sent nothing";
    ASSERT_GE(it->second, 0) << name << " was still moving";
    std::printf("  %s at rest %.2f s (experiment time) after the kill\n", name.c_str(),
                it->second - t_kill);
    EXPECT_LE(it->second - t_kill, kStopTimeout + 0.5) << name;
  }

  // A new server on the same store and port: intact, aborted, the samples kept.
  const std::string path = (tb.dir() / "testbed.db").string();
  tb.start_server({"--time-scale", std::to_string(kScale)}, tb.udp_port());
  expect_aborted_record(tb, path);
  db::Store store = db::Store::open(path, db::Store::Mode::kReadOnly);
  for (const auto& r : robots) {
    const std::string name = r["name"];
    const double t_last = newest_sample_t(store, name);
    const double lost_ms = (t_kill - t_last) / kScale * 1e3;
    std::printf("  %s: newest stored sample %.0f ms (wall) before the kill\n", name.c_str(),
                lost_ms);
    // Two flush intervals of the writer (50 ms each) and the report period.
    EXPECT_LE(lost_ms, 120.0) << name;
  }
  // The daemons find the new server (HELLO after 1.5 s of silence) and are served again.
  EXPECT_TRUE(eventually(
      [&] {
        const json rs = tb.get("/api/robots").body;
        if (rs.size() != 4) return false;
        for (const auto& r : rs)
          if (r["link"] != "connected") return false;
        return true;
      },
      10s));
  tb.server().signal(SIGTERM);
  EXPECT_EQ(tb.server().wait_exit(), 0);
}

// kill -9 of a1 (the leader of a3) and its restart, under the scenario's leader_loss.
struct KillFigures {
  double lost_after_s = -1;       // wall time from the kill to the server's "lost" [s]
  double lost_event_wall_s = -1;  // from the kill to the event, in the store [s of wall time]
  double t_kill = 0, t_restart = 0;
};

// The server at kScale running `scenario`, the pentagon's four daemons (into `d`), and
// the formation converged (|e| < 0.01 m) after t = 20 s; false if not within the guard.
bool start_converged_pentagon(Testbed& tb, const json& scenario, std::vector<Process*>& d) {
  tb.start_server(
      {"--time-scale", std::to_string(kScale), "--run", tb.write_scenario("p.json", scenario)});
  for (const auto& a : kPentagon) d.push_back(&tb.start_daemon(a));
  return eventually([&] { return experiment_t(tb) > 20 && converged(tb, 0.01); }, 60s, 20ms);
}

KillFigures kill_leader(Testbed& tb, std::vector<Process*>& d) {
  KillFigures k;
  k.t_kill = experiment_t(tb);
  const auto start = std::chrono::steady_clock::now();
  d[0]->kill_now();
  EXPECT_TRUE(eventually(
      [&] {
        if (robot(tb.get("/api/robots").body, "a1")["link"] != "lost") return false;
        k.lost_after_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        return true;
      },
      5s, 5ms));
  // The store has it a flush later.
  EXPECT_TRUE(eventually(
      [&] {
        for (const auto& e : events(tb, 1))
          if (e["agent"] == "a1" && e["kind"] == "lost")
            k.lost_event_wall_s = (e["t"].get<double>() - k.t_kill) / kScale;
        return k.lost_event_wall_s >= 0;
      },
      5s, 20ms));
  return k;
}

void restart_leader(Testbed& tb, std::vector<Process*>& d, KillFigures& k) {
  k.t_restart = experiment_t(tb);
  d[0] = &tb.start_daemon("a1");
  // Back: rejoined, assigned, started at the experiment's time, where it was.
  EXPECT_TRUE(eventually(
      [&] {
        const json a1 = robot(tb.get("/api/robots").body, "a1");
        return a1["link"] == "connected" && !a1["state"].is_null() &&
               a1["state"]["mode"] == "running" && a1["state"]["t"].get<double>() > k.t_restart;
      },
      10s, 5ms))
      << robot(tb.get("/api/robots").body, "a1").dump() << "\n"
      << joined(agent_events(events(tb, 1), "a1", k.t_restart));
}

void print_and_check_lost(const KillFigures& k) {
  std::printf(
      "a1 killed at t = %.2f s: marked lost after %.3f s (poll), event %.3f s after the kill\n",
      k.t_kill, k.lost_after_s, k.lost_event_wall_s);
  EXPECT_GE(k.lost_after_s, 0);
  EXPECT_LE(k.lost_after_s, 0.5);
  EXPECT_GE(k.lost_event_wall_s, 0);
  EXPECT_LE(k.lost_event_wall_s, 0.5);
}

TEST(DaemonKill, StopPolicyHoldsTheFollowerAndTakesTheDaemonBack) {
  Testbed tb("crash_daemon_stop");
  std::vector<Process*> d;
  ASSERT_TRUE(start_converged_pentagon(tb, pentagon(120), d)) << tb.server().err();
  KillFigures k = kill_leader(tb, d);
  print_and_check_lost(k);

  // a3 holds a controlled stop while its leader is away (its every report, from the
  // store); a2, a4 go on.
  ASSERT_TRUE(eventually(
      [&] { return robot(tb.get("/api/robots").body, "a3")["state"]["mode"] == "stopped"; }, 10s,
      5ms));
  std::this_thread::sleep_for(500ms);  // 5 s of experiment time
  const json rs = tb.get("/api/robots").body;
  const json a3 = robot(rs, "a3");
  EXPECT_TRUE(at_rest(a3));
  EXPECT_EQ(a3["state"]["mode"], "stopped");
  EXPECT_EQ(a3["state"]["stop_reason"], "timeout");
  double t_rest = -1, moved = 0;
  std::pair<double, double> still{NAN, NAN};
  for (const auto& x : samples(tb, 1, "a3", k.t_kill, a3["state"]["t"].get<double>())) {
    if (t_rest < 0 && at_rest(x) && x.mode == "stopped") t_rest = x.t;
    if (x.t < k.t_kill + kStopTimeout + 0.5) continue;
    EXPECT_TRUE(at_rest(x)) << "a3 moved at t = " << x.t;
    if (std::isnan(still.first)) still = {x.x, x.y};
    moved = std::max(moved, std::hypot(x.x - still.first, x.y - still.second));
  }
  std::printf("a3 at rest %.2f s after its leader was killed; moved %.1e m after\n",
              t_rest - k.t_kill, moved);
  EXPECT_GE(t_rest, k.t_kill);
  EXPECT_LE(t_rest - k.t_kill, kStopTimeout + 0.5);
  EXPECT_LT(moved, 1e-3);
  for (const char* name : {"a2", "a4"}) {
    EXPECT_EQ(robot(rs, name)["state"]["mode"], "running") << name;
    EXPECT_LT(robot(rs, name)["state"]["error"].get<double>(), 0.01) << name;
  }

  restart_leader(tb, d, k);
  const json a1 = robot(tb.get("/api/robots").body, "a1");
  std::printf("a1 back at t = %.2f s\n", a1["state"]["t"].get<double>());
  // Its new process went on from where the old one was last seen, not from the start.
  const auto before = samples(tb, 1, "a1", k.t_kill - 1, k.t_kill + 1);
  ASSERT_FALSE(before.empty());
  std::vector<Sample> after;  // the store has them a flush later
  ASSERT_TRUE(eventually(
      [&] {
        after = samples(tb, 1, "a1", k.t_restart, k.t_restart + 20);
        return !after.empty();
      },
      5s, 20ms));
  const double jump =
      std::hypot(after.front().x - before.back().x, after.front().y - before.back().y);
  std::printf("a1 restarted %.3f m from where it was last seen\n", jump);
  EXPECT_LT(jump, 0.05);
  // a1 and a3 converge again; a3 resumed on its own when a1's states came back.
  const double t_back = converged_at(tb, 0.02, 10s);
  ASSERT_GE(t_back, 0) << "the formation did not converge again";
  std::printf("formation |e| < 0.02 m %.2f s after a1 restarted\n", t_back - k.t_restart);
  // a1 rejoins within its motion limits (1 m/s, 0.5 m/s²) a slot that moved on some 10 m
  // while it was down (1 s of wall time, about 10 s of experiment time): 15 s measured.
  EXPECT_LE(t_back - k.t_restart, 40.0);

  // The events of the last mode changes reach the store within the writer's flush (50 ms):
  // a3 is running again (after rejoining its slot within its limits) just as it converges.
  json evs;
  eventually([&] {
    evs = events(tb, 1);
    return has(agent_events(evs, "a3", k.t_restart), "mode running");
  }, 5s);
  const auto e1 = agent_events(evs, "a1", k.t_kill - 1), e3 = agent_events(evs, "a3", k.t_kill - 1);
  std::printf("a1 events: %s\na3 events: %s\n", joined(e1).c_str(), joined(e3).c_str());
  for (const char* kind : {"lost", "rejoined", "assigned"}) EXPECT_TRUE(has(e1, kind)) << kind;
  for (const char* kind : {"leader_lost", "mode stopped", "leader_back", "mode running"})
    EXPECT_TRUE(has(e3, kind)) << kind;
  EXPECT_FALSE(has(e3, "rerouted"));
  for (const auto& e : evs) {
    if (e["kind"] == "leader_lost") {
      EXPECT_EQ(e["detail"]["policy"], "stop");
    }
  }
}

TEST(DaemonKill, ReferencePolicySwitchesTheFollowerToTheReferenceAndBack) {
  Testbed tb("crash_daemon_reference");
  json sc = pentagon(150);
  sc["leader_loss"] = "reference";
  std::vector<Process*> d;
  ASSERT_TRUE(start_converged_pentagon(tb, sc, d)) << tb.server().err();
  KillFigures k = kill_leader(tb, d);
  print_and_check_lost(k);

  // a3 follows the reference with the composed offset, and converges to it, still moving.
  double t_on_reference = -1;
  ASSERT_TRUE(eventually(
      [&] {
        const json e = tb.get("/api/experiments/1").body;
        for (const auto& a : e["agents"])
          if (a["id"] == "a3" && a["follows"] == "reference" && a["mode"] == "running" &&
              a["error"].is_number() && a["error"].get<double>() < 0.02) {
            t_on_reference = e["t"];
            return true;
          }
        return false;
      },
      10s, 10ms));
  std::printf("a3 on the reference with |e| < 0.02 m %.2f s after a1 was killed\n",
              t_on_reference - k.t_kill);
  EXPECT_LE(t_on_reference - k.t_kill, 20.0);
  std::this_thread::sleep_for(500ms);
  const json a3 = robot(tb.get("/api/robots").body, "a3");
  EXPECT_EQ(a3["state"]["mode"], "running");
  EXPECT_GT(std::abs(a3["state"]["v"].get<double>()), 0.3);
  EXPECT_LT(a3["state"]["error"].get<double>(), 0.02);

  restart_leader(tb, d, k);
  // a1 converges; then a3 goes back to following a1, and the formation is whole again.
  double t_back = -1;
  ASSERT_TRUE(eventually(
      [&] {
        const json e = tb.get("/api/experiments/1").body;
        for (const auto& a : e["agents"])
          if (a["id"] == "a3" && a["follows"] != "a1") return false;
        if (!converged(tb, 0.02)) return false;
        t_back = e["t"];
        return true;
      },
      10s, 10ms));
  std::printf("a3 follows a1 again, formation |e| < 0.02 m, %.2f s after a1 restarted\n",
              t_back - k.t_restart);
  EXPECT_LE(t_back - k.t_restart, 40.0);  // within the motion limits, as above

  const json evs = events(tb, 1);
  const auto e3 = agent_events(evs, "a3", k.t_kill - 1);
  std::printf("a3 events: %s\n", joined(e3).c_str());
  for (const char* kind : {"leader_lost", "rerouted", "leader_back"})
    EXPECT_TRUE(has(e3, kind)) << kind;
  std::vector<std::string> follows;
  for (const auto& e : evs)
    if (e["agent"] == "a3" && e["kind"] == "rerouted") follows.push_back(e["detail"]["follows"]);
  ASSERT_EQ(follows.size(), 2u);
  EXPECT_EQ(follows[0], "reference");
  EXPECT_EQ(follows[1], "a1");
  for (const auto& e : evs)
    if (e["agent"] == "a3" && e["kind"] == "rerouted" && e["detail"]["follows"] == "reference") {
      EXPECT_NEAR(e["detail"]["offset"][0].get<double>(), 1.05, 1e-9);
      EXPECT_NEAR(e["detail"]["offset"][1].get<double>(), 0.4, 1e-9);
      EXPECT_EQ(e["detail"]["ly_comp"], "exact");
    }
}

}  // namespace
}  // namespace testbed::it
