// Hardware in the loop (issue 7): testbed-robot with the serial drive against
// testbed-board-emu boards on pseudo-terminals, and testbed-server at time scale 1.
// The paper's two-robot circle experiment converges as with SimDrive, and each injected
// board fault leads to the documented safe behaviour (docs/hardware.md): a reported fault,
// zero torque, the robot coasting to rest, and recovery when the board comes back.
#include <fcntl.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <sstream>
#include <tuple>

#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

struct Agent {
  std::string id, robot_file, start;  // start: x,y,theta_deg as in the scenario
};
const Agent kA1{"a1", "hardware/agent1.json", "0,-0.6,90"};
const Agent kA2{"a2", "hardware/agent2.json", "-0.6,0.3,0"};

// One emulated board: a link that survives unplugging, a control FIFO, status every 50 ms.
class Board {
 public:
  Board(Testbed& tb, const Agent& a, const std::vector<std::string>& extra = {})
      : link_((tb.dir() / ("board_" + a.id)).string()),
        control_((tb.dir() / ("control_" + a.id)).string()) {
    std::vector<std::string> argv = {bin("testbed-board-emu"),
                                     "--robot",
                                     source(a.robot_file),
                                     "--start",
                                     a.start,
                                     "--link",
                                     link_,
                                     "--control",
                                     control_,
                                     "--status-every",
                                     "0.05"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    proc_ = std::make_unique<Process>(argv, tb.dir(), "board_" + a.id);
    proc_->wait_for_output(std::regex("^" + link_ + "\n"));
  }
  const std::string& device() const { return link_; }
  Process& process() { return *proc_; }
  // The newest status line.
  json status() {
    const std::string out = proc_->out();
    const auto end = out.rfind("}\n");
    if (end == std::string::npos) return nullptr;
    const auto begin = out.rfind('\n', end) + 1;
    return json::parse(out.substr(begin, end + 1 - begin), nullptr, false);
  }
  // A run-time fault: "stall 3", "silence 3", ...
  void inject(const std::string& line) {
    const int fd = ::open(control_.c_str(), O_WRONLY | O_NONBLOCK);
    ASSERT_GE(fd, 0) << control_;
    const std::string l = line + "\n";
    ASSERT_EQ(::write(fd, l.data(), l.size()), static_cast<ssize_t>(l.size()));
    ::close(fd);
  }
  // Board time of the first event `what` at or after board time `after`; -1 if none yet.
  double event_time(const std::string& what, double after) {
    const std::string err = proc_->err();
    const std::regex re(R"(testbed-board-emu: t=([0-9.]+) ([^\n]*))");
    for (auto it = std::sregex_iterator(err.begin(), err.end(), re); it != std::sregex_iterator();
         ++it) {
      const double t = std::stod((*it)[1]);
      if (t >= after && (*it)[2].str().find(what) == 0) return t;
    }
    return -1;
  }

 private:
  std::string link_, control_;
  std::unique_ptr<Process> proc_;
};

std::vector<std::string> hardware_daemon(const Board& b, const Agent& a) {
  return {"--plant", "hardware:serial:" + b.device(), "--robot", source(a.robot_file)};
}

json experiment_circle(double duration, bool only_a1 = false) {
  json j = load_json(source("scenarios/experiment_circle.json"));
  j["duration"] = duration;
  j["log_rate"] = 20;
  if (only_a1) j["agents"].erase(1);
  return j;
}

int count(const std::string& text, const std::string& what) {
  int n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST(HardwareLoop, TheTwoRobotCircleExperimentConvergesOnEmulatedBoards) {
  Testbed tb("hw_circle");
  Board b1(tb, kA1), b2(tb, kA2);
  const std::string file = tb.write_scenario("circle.json", experiment_circle(45));
  tb.start_server({"--run", file});
  Process& d1 = tb.start_daemon("a1", hardware_daemon(b1, kA1));
  Process& d2 = tb.start_daemon("a2", hardware_daemon(b2, kA2));

  std::map<std::string, double> worst, at40;
  int looks = 0;
  ASSERT_TRUE(eventually(
      [&] {
        const json e = tb.get("/api/experiments/1").body;
        if (e["status"] == "running" && e["t"].get<double>() >= 40.0) {
          for (const auto& a : e["agents"]) {
            if (a["error"].is_null()) continue;
            const std::string id = a["id"];
            if (!at40.count(id)) at40[id] = a["error"];
            worst[id] = std::max(worst[id], a["error"].get<double>());
          }
          ++looks;
        }
        return e["status"] == "finished";
      },
      80s, 50ms))
      << tb.server().err();
  EXPECT_GT(looks, 10);
  ASSERT_EQ(worst.size(), 2u);
  for (const auto& [id, w] : worst) {
    EXPECT_LT(w, 0.02) << id;
    std::printf("%s: |e| = %.4f m at 40 s, max %.4f m over 40..45 s\n", id.c_str(), at40[id], w);
  }
  const json robots = tb.get("/api/robots").body;
  for (const auto& [name, board] : {std::pair{"a1", &b1}, std::pair{"a2", &b2}}) {
    const json r = robot(robots, name);
    EXPECT_EQ(r["plant"], "hardware") << name;
    EXPECT_FALSE(r["state"].contains("true_pose")) << "hardware reports no true pose";
    // The daemon's odometry and the board's true pose agree (4096 ticks/rev, no ζ).
    const json s = board->status();
    EXPECT_LT(std::hypot(r["state"]["x"].get<double>() - s["x"].get<double>(),
                         r["state"]["y"].get<double>() - s["y"].get<double>()),
              0.01)
        << name;
  }
  // A busy machine may stall a process for longer than the 50 ms silence timeout or the
  // board's 100 ms watchdog: each such fault is reported and costs a few periods of zero
  // torque, and the experiment converges all the same. Counted, not asserted.
  for (const auto& [name, d, b] : {std::tuple{"a1", &d1, &b1}, std::tuple{"a2", &d2, &b2}})
    std::printf("%s: %d drive fault reports, %d board watchdog trips\n", name,
                count(d->err(), "drive fault"), count(b->process().err(), "watchdog tripped"));

  tb.server().signal(SIGTERM);
  EXPECT_EQ(tb.server().wait_exit(), 0);
  for (Process* d : {&d1, &d2}) {
    d->signal(SIGTERM);
    EXPECT_EQ(d->wait_exit(), 0) << d->err();
  }
  // The daemons' last COMMAND disabled the motors.
  for (Board* b : {&b1, &b2}) {
    EXPECT_TRUE(eventually([&] { return b->status()["enabled"] == false; }, 5s));
    b->process().signal(SIGTERM);
    EXPECT_EQ(b->process().wait_exit(), 0) << b->process().err();
    EXPECT_FALSE(fs::exists(fs::symlink_status(b->device()))) << "the emulator removes its link";
  }
}

TEST(HardwareLoop, TimeScaleIsRefusedWithAHardwareRobot) {
  Testbed tb("hw_timescale");
  Board b1(tb, kA1);
  tb.start_server({"--time-scale", "5"});
  tb.start_daemon("a1", hardware_daemon(b1, kA1));
  ASSERT_TRUE(eventually([&] { return tb.get("/api/robots").body.size() == 1; }, 10s));
  const HttpResult created = tb.post("/api/experiments", experiment_circle(30, true).dump());
  ASSERT_EQ(created.status, 201);
  HttpResult start;
  ASSERT_TRUE(eventually(
      [&] {
        start = tb.post("/api/experiments/1/start");
        return start.status != 409 || start.text.find("waiting") == std::string::npos;
      },
      10s));
  EXPECT_EQ(start.status, 409) << start.text;
  EXPECT_NE(start.text.find("time scale"), std::string::npos) << start.text;
}

struct Fault {
  std::string command;     // to the board's control FIFO
  std::string reason;      // in the daemon's "drive fault: ..." line
  std::string board_sees;  // the board's event when the motors go to zero torque
  double duration;         // [s]
};

TEST(HardwareLoop, EachBoardFaultStopsTheRobotSafelyAndItRecovers) {
  Testbed tb("hw_faults");
  Board b1(tb, kA1);
  const std::string file = tb.write_scenario("circle_a1.json", experiment_circle(300, true));
  tb.start_server({"--run", file});
  Process& d1 = tb.start_daemon("a1", hardware_daemon(b1, kA1));
  auto a1 = [&] { return robot(tb.get("/api/robots").body, "a1"); };
  // Running with |e| < 0.02 m in a report made after experiment time `after`.
  auto converged_after = [&](double after) {
    return [&, after] {
      const json r = a1();
      return !r.is_null() && !r["state"].is_null() && r["state"]["mode"] == "running" &&
             r["state"]["t"].get<double>() > after && r["state"]["error"].get<double>() < 0.02;
    };
  };
  ASSERT_TRUE(eventually(converged_after(10), 40s)) << d1.err();

  // Each fault lasts long enough for the coasting robot to come to rest (m/η = 1.5 s).
  const std::vector<Fault> faults = {
      {"silence 4", "no encoder frame", "host disabled the motors", 4},
      {"burst 4", "burst of bad frames", "host disabled the motors", 4},
      {"stall 4", "no encoder frame", "watchdog tripped", 4},
      {"unplug 4", "serial port closed", "watchdog tripped", 4},
  };
  for (const Fault& f : faults) {
    SCOPED_TRACE(f.command);
    const int faults_before = count(d1.err(), "drive fault: " + f.reason);
    const double v_before = b1.status()["v"].get<double>();
    ASSERT_GT(v_before, 0.01);
    const double t_board = b1.status()["t"].get<double>();
    b1.inject(f.command);
    const std::string kind = f.command.substr(0, f.command.find(' '));
    double t_begin = -1, t_zero = -1;
    ASSERT_TRUE(eventually(
        [&] {
          t_begin = b1.event_time("fault " + kind + " begins", t_board);
          t_zero = t_begin < 0 ? -1 : b1.event_time(f.board_sees, t_begin);
          return t_zero >= 0;
        },
        5s))
        << b1.process().err();
    // The daemon reports the fault, and its STATE shows zero torque.
    EXPECT_TRUE(
        eventually([&] { return count(d1.err(), "drive fault: " + f.reason) > faults_before; }, 5s))
        << d1.err();
    EXPECT_TRUE(eventually(
        [&] {
          const json s = a1()["state"];
          return s["tau_r"] == 0.0 && s["tau_l"] == 0.0 && s["mode"] == "fault";
        },
        5s))
        << "STATE reports mode fault with zero torque";
    // The robot coasts to rest with the motors at zero torque.
    ASSERT_TRUE(
        eventually([&] { return b1.event_time("fault " + kind + " ends", t_begin) >= 0; }, 10s));
    const double t_end = b1.event_time("fault " + kind + " ends", t_begin);
    json at_end;
    {
      // The last status line before the fault ended.
      const std::string out = b1.process().out();
      std::stringstream ss(out);
      for (std::string line; std::getline(ss, line);) {
        const json s = json::parse(line, nullptr, false);
        if (s.is_object() && s["t"].get<double>() < t_end) at_end = s;
      }
    }
    ASSERT_TRUE(at_end.is_object());
    EXPECT_LT(std::abs(at_end["v"].get<double>()), 0.25 * v_before) << at_end.dump();
    EXPECT_LT(std::abs(at_end["v"].get<double>()), 0.01) << at_end.dump();
    EXPECT_EQ(at_end["tau_r"], 0.0);
    // The motors are driven again once the daemon trusts the board, and |e| converges again.
    double t_enabled = -1;
    ASSERT_TRUE(eventually(
        [&] {
          t_enabled = b1.event_time("host enabled the motors", t_end);
          return t_enabled >= 0;
        },
        10s))
        << d1.err();
    EXPECT_TRUE(
        eventually([&] { return d1.err().rfind("drive ok") > d1.err().rfind("drive fault"); }, 5s));
    const double t_back = a1()["state"]["t"].get<double>();
    ASSERT_TRUE(eventually(converged_after(t_back + 1), 40s)) << d1.err();
    std::printf(
        "%-10s zero torque %.3f s after the fault began; motors driven again %.3f s after it "
        "ended\n",
        f.command.c_str(), t_zero - t_begin, t_enabled - t_end);
    EXPECT_LT(t_zero - t_begin, 0.5);
    EXPECT_LT(t_enabled - t_end, 2.0);
  }
  EXPECT_EQ(robot(tb.get("/api/robots").body, "a1")["link"], "connected");
  // Every fault is in the experiment's record: a `mode fault` event, then back to running.
  int fault_events = 0;
  EXPECT_TRUE(eventually([&] {
    fault_events = 0;
    for (const json& ev : tb.get("/api/experiments/1/events").body)
      if (ev["kind"] == "mode" && ev["detail"]["mode"] == "fault") ++fault_events;
    return fault_events >= static_cast<int>(faults.size());
  }, 5s)) << fault_events << " mode fault events";
  tb.server().signal(SIGTERM);
  EXPECT_EQ(tb.server().wait_exit(), 0);
  d1.signal(SIGTERM);
  EXPECT_EQ(d1.wait_exit(), 0) << d1.err();
  b1.process().signal(SIGTERM);
  EXPECT_EQ(b1.process().wait_exit(), 0);
}

TEST(HardwareLoop, AMissingBoardIsAFaultUntilItAppears) {
  Testbed tb("hw_missing");
  tb.start_server();
  const std::string link = (tb.dir() / "board_a1").string();
  Process& d1 = tb.start_daemon(
      "a1", {"--plant", "hardware:serial:" + link, "--robot", source(kA1.robot_file)});
  EXPECT_TRUE(eventually(
      [&] { return d1.err().find("drive fault: serial port closed") != std::string::npos; }, 5s))
      << d1.err();
  Board b1(tb, kA1);  // plugged in
  EXPECT_TRUE(eventually([&] { return d1.err().find("drive ok") != std::string::npos; }, 5s))
      << d1.err();
  EXPECT_TRUE(eventually([&] { return b1.status()["commands"].get<int>() > 10; }, 5s));
  EXPECT_EQ(b1.status()["enabled"], true) << "an idle robot's zero torque, from a trusted drive";
}

TEST(HardwareLoop, BadHardwareOptionsAreUsageErrors) {
  Testbed tb("hw_usage");
  tb.start_server();
  Process& no_file = tb.start_daemon("x1", {"--plant", "hardware:serial:/dev/null"});
  EXPECT_EQ(no_file.wait_exit(), 2);
  EXPECT_NE(no_file.err().find("--robot FILE.json"), std::string::npos) << no_file.err();
  Process& bad_baud = tb.start_daemon(
      "x2", {"--plant", "hardware:serial:/dev/null,baud=12345", "--robot", source(kA1.robot_file)});
  EXPECT_EQ(bad_baud.wait_exit(), 2);
  EXPECT_NE(bad_baud.err().find("12345"), std::string::npos) << bad_baud.err();
  Process& bad_kind = tb.start_daemon("x3", {"--plant", "hardware:can:0"});
  EXPECT_EQ(bad_kind.wait_exit(), 2);
  Process emu({bin("testbed-board-emu"), "--drop-frames", "2"}, tb.dir(), "emu_bad");
  EXPECT_EQ(emu.wait_exit(), 2);
  EXPECT_NE(emu.err().find("--drop-frames"), std::string::npos) << emu.err();
}

}  // namespace
}  // namespace testbed::it
