// testbed-board-emu: a motor board on a pseudo-terminal, for hardware-in-the-loop runs of
// testbed-robot --plant hardware:serial:DEVICE. Prints the device path on the first line of
// stdout, then runs the board in real time until SIGINT/SIGTERM (or --duration).
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <functional>
#include <numbers>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "common/cli.h"
#include "robot_client/board_emulator.h"
#include "scenario/scenario.h"

namespace {

using namespace testbed;
using robot::BoardFault;

constexpr const char* kFooter =
    "Emulates a motor board (docs/hardware.md) on a pseudo-terminal and prints its device\n"
    "path (the --link path when given) on the first line of stdout. With --status-every,\n"
    "one JSON line of the true state follows every S seconds. Events go to stderr.\n"
    "--control FIFO takes lines at run time: 'stall S', 'silence S', 'burst S', 'unplug S',\n"
    "'crc P', 'drop P', 'status'.\n"
    "Exit codes: 0 stopped by SIGINT/SIGTERM or --duration, 1 runtime failure, 2 bad usage.";

using cli::UsageError;  // a bad value, on the command line or a --control line

double to_double(const std::string& flag, const std::string& v) {
  double out = 0;
  const auto r = std::from_chars(v.data(), v.data() + v.size(), out);
  if (r.ec != std::errc() || r.ptr != v.data() + v.size() || !std::isfinite(out))
    throw UsageError(flag + ": expected a number (got '" + v + "')");
  return out;
}

long long to_whole(const std::string& flag, const std::string& v, long long lo, long long hi) {
  long long out = 0;
  const auto r = std::from_chars(v.data(), v.data() + v.size(), out);
  if (r.ec != std::errc() || r.ptr != v.data() + v.size() || out < lo || out > hi)
    throw UsageError(flag + ": expected a whole number in " + std::to_string(lo) + ".." +
                     std::to_string(hi) + " (got '" + v + "')");
  return out;
}

double probability(const std::string& flag, const std::string& v) {
  const double p = to_double(flag, v);
  if (p < 0 || p > 1) throw UsageError(flag + ": expected a probability in 0..1 (got '" + v + "')");
  return p;
}

struct Options {
  robot::BoardConfig board;
  std::string control;
  double status_every = 0, duration = 0;
  bool quiet = false;
};

// What the command line gives before it is checked as a whole (finish()).
struct Given {
  std::string robot_name = "agent1";
  std::optional<int> ticks;
  double after[robot::kBoardFaults] = {}, length[robot::kBoardFaults] = {};
};

void add_options(CLI::App& app, Options& o, Given& g) {
  cli::setup(app, kFooter);
  // A value converted by `to` when CLI11 runs the option's callback (after parsing).
  auto value = [&app](const std::string& flag, std::function<void(const std::string&)> to,
                      const std::string& help, const std::string& type) {
    return app.add_option_function<std::string>(flag, std::move(to), help)->type_name(type);
  };
  value(
      "--robot", [&g](const std::string& v) { g.robot_name = v; },
      "the robot's parameters and hardware (default agent1)", "agent1|agent2|FILE.json");
  value(
      "--start",
      [&o](const std::string& v) {
        std::vector<double> xs;
        std::stringstream ss(v);
        for (std::string part; std::getline(ss, part, ',');)
          xs.push_back(to_double("--start", part));
        if (xs.size() != 3) throw UsageError("--start: expected X,Y,THETA_DEG (got '" + v + "')");
        o.board.start = {xs[0], xs[1], xs[2] * std::numbers::pi / 180.0};
      },
      "the robot's start pose [m, m, degrees]", "X,Y,THETA_DEG");
  value(
      "--ticks",
      [&g](const std::string& v) {
        g.ticks = static_cast<int>(to_whole("--ticks", v, 1, 1'000'000'000));
      },
      "encoder ticks per wheel revolution (default the robot file's)", "N");
  value(
      "--zeta", [&o](const std::string& v) { o.board.zeta = to_double("--zeta", v); },
      "an error ζ added to each wheel's travel per ENCODER frame [m]", "M");
  value(
      "--seed",
      [&o](const std::string& v) {
        o.board.seed = static_cast<std::uint64_t>(to_whole("--seed", v, 0, LLONG_MAX));
      },
      "the seed of the random faults and the boot id (default 1)", "N");
  value(
      "--encoder-rate",
      [&o](const std::string& v) { o.board.encoder_rate = to_double("--encoder-rate", v); },
      "ENCODER frames per second (default 200)", "HZ");
  value(
      "--initial-count",
      [&o](const std::string& v) {
        o.board.initial_count = to_whole("--initial-count", v, INT32_MIN, INT32_MAX);
      },
      "both counters at power-up (to exercise wrap-around)", "N");
  value(
      "--link", [&o](const std::string& v) { o.board.link = v; },
      "a symlink to the device that survives unplugging", "PATH");
  value(
      "--control", [&o](const std::string& v) { o.control = v; },
      "a FIFO of control lines at run time (below)", "FIFO");
  value(
      "--status-every",
      [&o](const std::string& v) { o.status_every = to_double("--status-every", v); },
      "one JSON line of the true state on stdout every S seconds", "S");
  value(
      "--duration", [&o](const std::string& v) { o.duration = to_double("--duration", v); },
      "stop after S seconds (default: at SIGINT/SIGTERM)", "S");
  app.add_flag("--quiet", o.quiet, "no events on stderr");
  value(
      "--crc-errors",
      [&o](const std::string& v) { o.board.crc_error_rate = probability("--crc-errors", v); },
      "the probability of a frame with a bad CRC", "P");
  value(
      "--drop-frames",
      [&o](const std::string& v) { o.board.drop_rate = probability("--drop-frames", v); },
      "the probability of a frame dropped", "P");
  for (int k = 0; k < robot::kBoardFaults; ++k) {
    const std::string name = robot::to_string(static_cast<BoardFault>(k));
    for (const bool is_after : {true, false}) {
      const std::string flag = "--" + name + (is_after ? "-after" : "-for");
      double* into = is_after ? &g.after[k] : &g.length[k];
      value(
          flag,
          [flag, into](const std::string& v) {
            *into = to_double(flag, v);
            if (*into < 0) throw UsageError(flag + ": must be >= 0");
          },
          is_after ? "the " + name + " fault S seconds in (with --" + name + "-for)"
                   : "the " + name + " fault's length",
          "S");
    }
  }
}

// The board from what was given, checked as a whole.
void finish(Options& o, const Given& g) {
  if (auto b = robot::builtin_hardware_robot(g.robot_name)) {
    o.board.params = b->params;
    o.board.hardware = *b->hardware;
  } else if (g.robot_name.ends_with(".json")) {
    const robot::RobotFile f = robot::read_robot_file(g.robot_name);
    if (!f.hardware)
      throw UsageError(g.robot_name + ": needs ticks_per_rev and torque_per_count for a board");
    o.board.params = f.params;
    o.board.hardware = *f.hardware;
  } else {
    throw UsageError("--robot: expected agent1, agent2 or a FILE.json (got '" + g.robot_name +
                     "')");
  }
  if (g.ticks) o.board.hardware.ticks_per_rev = *g.ticks;
  for (int k = 0; k < robot::kBoardFaults; ++k) {
    const std::string name = robot::to_string(static_cast<BoardFault>(k));
    if (g.after[k] > 0 && g.length[k] <= 0)
      throw UsageError("--" + name + "-after needs --" + name + "-for");
    if (g.length[k] > 0)
      o.board.faults.push_back({static_cast<BoardFault>(k), g.after[k], g.length[k]});
  }
  if (o.status_every < 0 || o.duration < 0)
    throw UsageError("--status-every, --duration: must be >= 0");
  try {
    o.board.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
}

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void print_status(const robot::BoardEmulator& b) {
  const auto& s = b.state();
  const auto tau = b.torque();
  std::string faults;
  for (int k = 0; k < robot::kBoardFaults; ++k)
    if (b.fault_active(static_cast<BoardFault>(k)))
      faults += std::string(faults.empty() ? "" : ",") + "\"" +
                robot::to_string(static_cast<BoardFault>(k)) + "\"";
  std::printf(
      "{\"t\":%.3f,\"x\":%.6f,\"y\":%.6f,\"theta\":%.6f,\"v\":%.6f,\"omega\":%.6f,\"tau_r\":%.4f,"
      "\"tau_l\":%.4f,\"enabled\":%s,\"watchdog\":%s,\"plugged\":%s,\"faults\":[%s],\"commands\":%"
      "llu,"
      "\"frames\":%llu}\n",
      b.time(), s.x, s.y, s.theta, s.v, s.omega, tau.right, tau.left,
      b.enabled() ? "true" : "false", b.watchdog_tripped() ? "true" : "false",
      b.plugged() ? "true" : "false", faults.c_str(),
      static_cast<unsigned long long>(b.stats().commands),
      static_cast<unsigned long long>(b.stats().frames_sent));
  std::fflush(stdout);
}

// Run-time fault injection: lines from a FIFO.
class ControlFifo {
 public:
  explicit ControlFifo(const std::string& path) : path_(path) {
    if (path.empty()) return;
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) {
      if (::mkfifo(path.c_str(), 0600) != 0)
        throw std::runtime_error(path + ": " + std::strerror(errno));
      created_ = true;
    } else if (!S_ISFIFO(st.st_mode)) {
      throw std::runtime_error(path + ": exists and is not a FIFO");
    }
    fd_ = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);  // RDWR: never EOF
    if (fd_ < 0) throw std::runtime_error(path + ": " + std::strerror(errno));
  }
  ~ControlFifo() {
    if (fd_ >= 0) ::close(fd_);
    if (created_) ::unlink(path_.c_str());
  }
  template <class OnLine>
  void poll(OnLine&& on_line) {
    if (fd_ < 0) return;
    char buf[256];
    for (ssize_t n; (n = ::read(fd_, buf, sizeof buf)) > 0;) {
      pending_.append(buf, static_cast<std::size_t>(n));
      for (std::size_t nl; (nl = pending_.find('\n')) != std::string::npos;) {
        on_line(pending_.substr(0, nl));
        pending_.erase(0, nl + 1);
      }
    }
  }

 private:
  std::string path_, pending_;
  int fd_ = -1;
  bool created_ = false;
};

void control_line(robot::BoardEmulator& b, const std::string& line, double now) {
  std::stringstream ss(line);
  std::string cmd, arg;
  ss >> cmd >> arg;
  try {
    if (cmd.empty()) return;
    if (cmd == "status") return print_status(b);
    if (cmd == "crc") return b.set_crc_error_rate(probability("crc", arg));
    if (cmd == "drop") return b.set_drop_rate(probability("drop", arg));
    if (const auto kind = robot::board_fault_from(cmd)) {
      const double d = to_double(cmd, arg);
      if (d <= 0) throw UsageError(cmd + ": duration must be > 0");
      return b.inject(*kind, now, d);
    }
    throw UsageError("unknown command '" + cmd + "'");
  } catch (const UsageError& e) {
    std::fprintf(stderr, "testbed-board-emu: control: %s\n", e.what());
  }
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  Given given;
  CLI::App app{
      "testbed-board-emu: a motor board on a pseudo-terminal, for hardware-in-the-loop "
      "runs of testbed-robot --plant hardware:serial:DEVICE.",
      "testbed-board-emu"};
  add_options(app, o, given);
  try {
    app.parse(argc, argv);
    finish(o, given);
  } catch (const CLI::Error& e) {
    return cli::exit(app, e);
  } catch (const scenario::ScenarioError& e) {
    std::fprintf(stderr, "testbed-board-emu: %s\n", e.what());
    return 2;
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);
  try {
    robot::BoardEmulator board(o.board);
    ControlFifo control(o.control);
    if (!o.quiet)
      board.on_event = [](double t, const std::string& what) {
        std::fprintf(stderr, "testbed-board-emu: t=%.3f %s\n", t, what.c_str());
      };
    std::printf("%s\n", board.device().c_str());
    std::fflush(stdout);
    if (!o.quiet)
      std::fprintf(
          stderr,
          "testbed-board-emu: board on %s (%d ticks/rev, %.0f Hz encoder frames, boot id %08x)\n",
          board.slave_path().c_str(), o.board.hardware.ticks_per_rev, o.board.encoder_rate,
          board.boot_id());
    const std::int64_t period = static_cast<std::int64_t>(1e9 / o.board.plant_rate);
    const std::int64_t t0 = mono_ns();
    std::int64_t next = t0;
    double next_status = 0;
    while (!g_stop) {
      const double now = static_cast<double>(mono_ns() - t0) * 1e-9;
      if (o.duration > 0 && now >= o.duration) break;
      control.poll([&](const std::string& line) { control_line(board, line, now); });
      board.step(now);
      if (o.status_every > 0 && now >= next_status) {
        print_status(board);
        next_status += o.status_every;
        if (next_status < now) next_status = now + o.status_every;
      }
      next += period;
      if (mono_ns() - next > 500'000'000) next = mono_ns();  // far behind (a stall): resume now
      timespec ts{static_cast<time_t>(next / 1'000'000'000),
                  static_cast<long>(next % 1'000'000'000)};
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts,
                      nullptr);  // EINTR: the loop checks g_stop
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "testbed-board-emu: %s\n", e.what());
    return 1;
  }
  return 0;
}
