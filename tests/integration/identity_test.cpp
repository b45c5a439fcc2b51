// Who is a robot (issue 12 item 6, and the daemon part of item 15). Without --key, a second
// local process took over robot a1's name 0.35 s after the real daemon went silent
// (SIGSTOP), got its ASSIGN and START, and its forged STATEs were relayed to a1's follower
// a3, which drove at 3.4 m/s to a point the impostor chose; the real daemon was then
// refused for the rest of the run. Now a HELLO for a name with another secret than its
// daemon's is refused while that daemon's socket is open; the real one, back, is taken
// at once. The limit: a name no daemon holds yet is taken by whoever says HELLO first; the
// daemon refused then backs off, says so once, and gets the name when the holder is gone.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/random.h>

#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cmath>
#include <thread>

#include "control/robot_params.h"
#include "protocol/messages.h"
#include "tests/integration/faults.h"
#include "tests/protocol/datagram_util.h"

namespace testbed::it {
namespace {

using namespace std::chrono_literals;
namespace asio = boost::asio;
using asio::ip::udp;

constexpr double kScale = 10;
constexpr double kPx = 0, kPy = -60;  // where the impostor tells a1's follower a1 is [m]

protocol::Secret random_secret() {
  protocol::Secret s{};
  EXPECT_EQ(::getrandom(s.data(), s.size(), 0), static_cast<ssize_t>(s.size()));
  return s;
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// A local process that knows the protocol but not a1's secret: it says HELLO as `name`
// every 100 ms, ACKs whatever command it gets, and sends a STATE every 20 ms placing the
// robot at (kPx, kPy), driving at 3.4 m/s, as the robot id it was given, or else the
// real one's (`fallback_id`).
class Impostor {
 public:
  Impostor(unsigned short server_port, std::string name, std::uint32_t fallback_id, double t0)
      : sock_(io_, udp::endpoint(asio::ip::make_address("127.0.0.1"), 0)),
        server_(asio::ip::make_address("127.0.0.1"), server_port),
        name_(std::move(name)),
        id_(fallback_id),
        t0_(t0) {
    sock_.non_blocking(true);
    // Not inherited by the processes the test starts later: a daemon holding this socket
    // too would keep its port open after the impostor closes it.
    ::fcntl(sock_.native_handle(), F_SETFD, FD_CLOEXEC);
  }
  ~Impostor() { stop(); }
  void start() {
    thread_ = std::thread([this] { run(); });
  }
  void stop() {
    done_ = true;
    if (thread_.joinable()) thread_.join();
  }
  udp::endpoint endpoint() const { return sock_.local_endpoint(); }
  std::atomic<int> welcomed{0}, refused{0}, assigns{0}, starts{0}, states{0};

 private:
  template <class M>
  void send(const M& m) {
    const auto d = protocol::datagram_of(m, id_, ++seq_);
    boost::system::error_code ec;
    sock_.send_to(asio::buffer(d), server_, 0, ec);
  }
  void run() {
    protocol::Hello h;
    h.name.assign(name_);
    h.params = {27, 1.42, 18.0, 9.47, 0.23, 0.101, 0};
    h.control_rate = 100;
    h.report_rate = 50;
    h.secret = random_secret();
    const auto start = std::chrono::steady_clock::now();
    auto last_hello = start - 1s;
    std::array<std::uint8_t, 2048> buf{};
    while (!done_) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last_hello >= 100ms) send(h), last_hello = now;
      protocol::State s;
      s.experiment = 1;
      s.t = t0_ + std::chrono::duration<double>(now - start).count() * kScale + 1;
      s.mode = protocol::Mode::kRunning;
      s.x = kPx, s.y = kPy, s.theta = -M_PI / 2, s.v = 3.4;
      send(s);
      ++states;
      for (;;) {
        udp::endpoint from;
        boost::system::error_code ec;
        const std::size_t n = sock_.receive_from(asio::buffer(buf), from, 0, ec);
        if (ec) break;
        const protocol::Decoded d = protocol::decode({buf.data(), n});
        if (!d.ok()) continue;
        if (const auto* w = std::get_if<protocol::Welcome>(&d.message)) {
          if (w->status == protocol::WelcomeStatus::kOk)
            ++welcomed, id_ = w->robot_id;
          else
            ++refused;
        } else if (const auto* a = std::get_if<protocol::Assign>(&d.message)) {
          ++assigns;
          send(protocol::Ack{protocol::MsgType::kAssign, d.header.seq, protocol::AckStatus::kOk});
          (void)a;
        } else if (std::get_if<protocol::Start>(&d.message)) {
          ++starts;
          send(protocol::Ack{protocol::MsgType::kStart, d.header.seq, protocol::AckStatus::kOk});
        }
      }
      std::this_thread::sleep_for(20ms);
    }
  }

  asio::io_context io_;
  udp::socket sock_;
  udp::endpoint server_;
  std::string name_;
  std::uint32_t id_;
  std::uint32_t seq_ = 0;
  double t0_;
  std::atomic<bool> done_{false};
  std::thread thread_;
};

TEST(Identity, AnImpostorCannotTakeTheNameOfAStoppedDaemon) {
  Testbed tb("identity_impostor");
  tb.start_server({"--time-scale", std::to_string(kScale), "--run",
                   tb.write_scenario("p.json", pentagon(300))});
  std::vector<Process*> d;
  for (const auto& a : kPentagon) d.push_back(&tb.start_daemon(a));
  ASSERT_TRUE(eventually([&] { return experiment_t(tb) > 20 && converged(tb, 0.01); }, 60s, 20ms))
      << tb.server().err();
  const json a1 = robot(tb.get("/api/robots").body, "a1");
  const std::string a1_endpoint = a1["endpoint"];
  const auto a1_id = a1["id"].get<std::uint32_t>();

  // a1 goes silent, its process alive: the server marks it lost.
  const double t_stop = experiment_t(tb);
  d[0]->signal(SIGSTOP);
  ASSERT_TRUE(eventually([&] { return robot(tb.get("/api/robots").body, "a1")["link"] == "lost"; },
                         5s, 5ms));
  // The impostor, for 2.5 s of wall time (25 s of experiment time).
  Impostor imp(tb.udp_port(), "a1", a1_id, experiment_t(tb));
  imp.start();
  std::this_thread::sleep_for(2500ms);
  const json during = robot(tb.get("/api/robots").body, "a1");
  const double t_cont = experiment_t(tb);
  d[0]->signal(SIGCONT);
  const auto cont = std::chrono::steady_clock::now();
  // The real a1 is taken back: its link, its endpoint, its states.
  EXPECT_TRUE(eventually(
      [&] {
        const json r = robot(tb.get("/api/robots").body, "a1");
        return r["link"] == "connected" && r["endpoint"] == a1_endpoint && !r["state"].is_null() &&
               r["state"]["mode"] == "running" && r["state"]["t"].get<double>() > t_cont;
      },
      10s, 5ms))
      << robot(tb.get("/api/robots").body, "a1").dump();
  std::printf("a1 running again, from its own endpoint, %.3f s (wall) after SIGCONT\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - cont).count());
  std::this_thread::sleep_for(500ms);  // the impostor goes on after a1 is back
  imp.stop();

  std::printf("impostor: %d HELLOs refused, %d welcomed, %d ASSIGN, %d START, %d STATEs sent\n",
              imp.refused.load(), imp.welcomed.load(), imp.assigns.load(), imp.starts.load(),
              imp.states.load());
  EXPECT_EQ(imp.welcomed.load(), 0);
  EXPECT_EQ(imp.assigns.load(), 0);
  EXPECT_EQ(imp.starts.load(), 0);
  EXPECT_GT(imp.refused.load(), 0);  // told, not left guessing
  EXPECT_EQ(during["endpoint"], a1_endpoint) << during.dump();

  // a3, a1's follower, never drove toward the impostor's point.
  const auto a3 = samples(tb, 1, "a3", t_stop, t_cont + 5);
  ASSERT_FALSE(a3.empty());
  const double d0 = std::hypot(a3.front().x - kPx, a3.front().y - kPy);
  double closest = d0, vmax = 0;
  for (const auto& s : a3) {
    closest = std::min(closest, std::hypot(s.x - kPx, s.y - kPy));
    vmax = std::max(vmax, std::abs(s.v));
  }
  std::printf("a3 from a1's stop to 5 s after a1 is back: %zu samples, %.2f m closer to the "
              "impostor's point at most, peak speed %.2f m/s\n",
              a3.size(), d0 - closest, vmax);
  EXPECT_LT(d0 - closest, 1.0);
  // Cruise 0.42 to 0.58 m/s; rejoining after its stop within the robot's motion limits.
  EXPECT_LE(vmax, control::kDefaultMaxSpeed + 0.05);

  const auto e1 = agent_events(events(tb, 1), "a1", t_stop);
  std::printf("a1 events: %s\n", joined(e1).c_str());
  EXPECT_TRUE(has(e1, "hello_refused"));
  EXPECT_NE(tb.server().err().find("without --key any local process can"), std::string::npos);
}

TEST(Identity, ANameClaimedFirstKeepsTheDaemonOutUntilItsHolderIsGone) {
  Testbed tb("identity_claimed");
  tb.start_server();
  // A process claims a1 before its daemon starts (the documented limit without --key).
  auto squatter = std::make_unique<Impostor>(tb.udp_port(), "a1", 0, 0.0);
  const udp::endpoint held = squatter->endpoint();
  const std::string held_text = "127.0.0.1:" + std::to_string(held.port());
  squatter->start();
  ASSERT_TRUE(eventually([&] { return squatter->welcomed.load() > 0; }, 5s, 5ms));
  squatter->stop();  // silent from now on, its socket open

  Process& daemon = tb.start_daemon("a1");
  // 3 s: the name stays with the socket that holds it, however silent; the daemon says it
  // once and backs off (before: a HELLO and a line every 100 ms).
  std::this_thread::sleep_for(3s);
  EXPECT_EQ(robot(tb.get("/api/robots").body, "a1")["endpoint"], held_text);
  const std::string err = daemon.err();
  std::printf("daemon's stderr after 3 s:\n%s", err.c_str());
  EXPECT_EQ(count(err, "a1: refused: name in use"), 1u);
  EXPECT_EQ(count(err, "still refused"), 0u);

  // The holder's socket closes: the daemon's next HELLO (at most 5 s later) takes the name.
  squatter.reset();
  ASSERT_TRUE(eventually(
      [&] {
        const json r = robot(tb.get("/api/robots").body, "a1");
        return r["link"] == "connected" && r["endpoint"] != held_text;
      },
      10s, 10ms))
      << tb.server().err() << daemon.err();
  EXPECT_TRUE(eventually([&] { return daemon.err().find("a1: taken after ") != std::string::npos; }, 5s));
  std::printf("%s", daemon.err().c_str());
}

}  // namespace
}  // namespace testbed::it
