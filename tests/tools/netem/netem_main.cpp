// testbed-netem: a UDP impairment proxy for the testbed's loopback tests (the kernel's
// netem is not available on the lab machines). It sits between the robot daemons and
// testbed-server and applies loss, delay with jitter, duplication, reordering and
// outages, per direction, from a seed. See docs/reliability.md, "Faults".
#include <unistd.h>

#include <boost/asio/io_context.hpp>
#include <boost/asio/posix/stream_descriptor.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/streambuf.hpp>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <functional>
#include <istream>
#include <optional>
#include <sstream>
#include <string>

#include "tests/tools/netem/netem_proxy.h"

namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace testbed::netem;

constexpr const char* kUsage =
    "usage: testbed-netem --listen 127.0.0.1:PORT --server 127.0.0.1:PORT [--seed N]\n"
    "                     [--up | --down | --both] [--loss PCT] [--delay MS] [--jitter MS]\n"
    "                     [--duplicate PCT] [--reorder PCT] [--reorder-gap MS]\n"
    "                     [--outage START_S:DURATION_S]... [--signal-outage DURATION_S]\n"
    "                     [--stdin]\n"
    "  Daemons send to --listen (port 0: a free one, printed on stdout); the proxy forwards\n"
    "  to --server from one socket per daemon. Loopback addresses only.\n"
    "  --up / --down / --both choose the direction the options after them set (default both):\n"
    "  up is daemon -> server, down is server -> daemon.\n"
    "  --loss, --duplicate, --reorder: percentages; --delay D --jitter J: uniform in D +- J ms;\n"
    "  --reorder: held back by --reorder-gap ms (default 10) so that later datagrams overtake.\n"
    "  --outage START_S:DURATION_S: drop everything in that window of seconds since start.\n"
    "  --signal-outage DURATION_S: SIGUSR1 starts an outage that long, at once.\n"
    "  --stdin: commands on stdin, one a line: 'outage SECONDS [up|down|both]', 'stats'.\n"
    "  SIGUSR2 prints the statistics; SIGTERM / SIGINT print them and exit 0.\n"
    "  Exit codes: 0 stopped by a signal, 1 runtime failure, 2 bad usage.\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Options {
  ProxyConfig proxy;
  std::optional<double> signal_outage;
  bool signal_up = true, signal_down = true;
  bool use_stdin = false;
};

double number(const std::string& flag, const std::string& v) {
  double x = 0;
  const auto r = std::from_chars(v.data(), v.data() + v.size(), x);
  if (v.empty() || r.ec != std::errc() || r.ptr != v.data() + v.size() || !std::isfinite(x))
    throw UsageError(flag + ": expected a number (got '" + v + "')");
  return x;
}

udp::endpoint endpoint(const std::string& flag, const std::string& v) {
  const auto colon = v.rfind(':');
  if (colon == std::string::npos)
    throw UsageError(flag + ": expected 127.0.0.1:PORT (got '" + v + "')");
  boost::system::error_code ec;
  const auto addr = asio::ip::make_address(v.substr(0, colon), ec);
  if (ec) throw UsageError(flag + ": not an IP address: '" + v.substr(0, colon) + "'");
  if (!addr.is_loopback()) throw UsageError(flag + " " + v + ": loopback addresses only");
  const double port = number(flag + " port", v.substr(colon + 1));
  if (port < 0 || port > 65535 || port != std::floor(port))
    throw UsageError(flag + ": expected a port 0..65535 (got '" + v.substr(colon + 1) + "')");
  return {addr, static_cast<unsigned short>(port)};
}

Options parse(int argc, char** argv) {
  Options o;
  bool up = true, down = true, have_listen = false, have_server = false;
  auto set = [&](auto&& apply) {
    if (up) apply(o.proxy.up);
    if (down) apply(o.proxy.down);
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(a + " needs a value");
      return argv[++i];
    };
    auto percent = [&]() {
      const double p = number(a, value());
      if (p < 0 || p > 100)
        throw UsageError(a + ": expected a percentage in [0, 100] (got " + argv[i] + ")");
      return p / 100;
    };
    auto millis = [&]() {
      const double ms = number(a, value());
      if (ms < 0) throw UsageError(a + ": expected milliseconds >= 0 (got " + argv[i] + ")");
      return ms / 1e3;
    };
    if (a == "--listen")
      o.proxy.listen = endpoint(a, value()), have_listen = true;
    else if (a == "--server")
      o.proxy.server = endpoint(a, value()), have_server = true;
    else if (a == "--seed") {
      const double s = number(a, value());
      if (s < 0 || s != std::floor(s) || s > 9e15)
        throw UsageError("--seed: expected a whole number >= 0");
      o.proxy.seed = static_cast<std::uint64_t>(s);
    } else if (a == "--up")
      up = true, down = false;
    else if (a == "--down")
      up = false, down = true;
    else if (a == "--both")
      up = down = true;
    else if (a == "--loss") {
      const double p = percent();
      set([&](Impairment& m) { m.loss = p; });
    } else if (a == "--duplicate") {
      const double p = percent();
      set([&](Impairment& m) { m.duplicate = p; });
    } else if (a == "--reorder") {
      const double p = percent();
      set([&](Impairment& m) { m.reorder = p; });
    } else if (a == "--delay") {
      const double s = millis();
      set([&](Impairment& m) { m.delay = s; });
    } else if (a == "--jitter") {
      const double s = millis();
      set([&](Impairment& m) { m.jitter = s; });
    } else if (a == "--reorder-gap") {
      const double s = millis();
      set([&](Impairment& m) { m.reorder_gap = s; });
    } else if (a == "--outage") {
      Outage out;
      try {
        out = parse_outage(value());
      } catch (const std::invalid_argument& e) {
        throw UsageError(e.what());
      }
      if (up) o.proxy.up_outages.push_back(out);
      if (down) o.proxy.down_outages.push_back(out);
    } else if (a == "--signal-outage") {
      const double s = number(a, value());
      if (s <= 0) throw UsageError("--signal-outage: expected seconds > 0");
      o.signal_outage = s, o.signal_up = up, o.signal_down = down;
    } else if (a == "--stdin")
      o.use_stdin = true;
    else if (a == "-h" || a == "--help")
      throw UsageError("");
    else
      throw UsageError("unknown option '" + a + "'");
  }
  if (!have_listen) throw UsageError("--listen 127.0.0.1:PORT is required");
  if (!have_server) throw UsageError("--server 127.0.0.1:PORT is required");
  try {
    o.proxy.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  return o;
}

void say(const std::string& line) {
  std::printf("testbed-netem: %s\n", line.c_str());
  std::fflush(stdout);
}

// Reads control commands from stdin, one a line.
class StdinControl {
 public:
  StdinControl(asio::io_context& io, NetemProxy& proxy)
      : in_(io, ::dup(STDIN_FILENO)), proxy_(proxy) {}
  void start() { read(); }

 private:
  void read() {
    asio::async_read_until(in_, buf_, '\n',
                           [this](const boost::system::error_code& ec, std::size_t) {
                             if (ec) return;  // EOF or closed: no more commands
                             std::istream is(&buf_);
                             std::string line;
                             std::getline(is, line);
                             run(line);
                             read();
                           });
  }
  void run(const std::string& line) {
    std::istringstream ss(line);
    std::string cmd, dir = "both";
    ss >> cmd;
    if (cmd == "stats") return say("stats " + proxy_.stats().dump());
    if (cmd == "outage") {
      double s = 0;
      if (!(ss >> s) || s <= 0) return say("error: outage SECONDS [up|down|both]");
      ss >> dir;
      if (dir != "up" && dir != "down" && dir != "both")
        return say("error: outage SECONDS [up|down|both]");
      proxy_.outage_now(s, dir != "down", dir != "up");
      char text[96];
      std::snprintf(text, sizeof text, "outage %s %.3f s from t=%.3f", dir.c_str(), s,
                    proxy_.now());
      return say(text);
    }
    if (!cmd.empty()) say("error: unknown command '" + cmd + "' (outage, stats)");
  }
  asio::posix::stream_descriptor in_;
  asio::streambuf buf_;
  NetemProxy& proxy_;
};

}  // namespace

int main(int argc, char** argv) {
  Options o;
  try {
    o = parse(argc, argv);
  } catch (const UsageError& e) {
    if (*e.what()) std::fprintf(stderr, "testbed-netem: %s\n", e.what());
    std::fputs(kUsage, *e.what() ? stderr : stdout);
    return *e.what() ? 2 : 0;
  }
  asio::io_context io;
  std::optional<NetemProxy> proxy;
  try {
    proxy.emplace(io, o.proxy);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "testbed-netem: %s\n", e.what());
    return 1;
  }
  proxy->start();
  say("127.0.0.1:" + std::to_string(proxy->port()) + " -> " + o.proxy.server.address().to_string() +
      ":" + std::to_string(o.proxy.server.port()));

  std::optional<StdinControl> control;
  if (o.use_stdin) {
    control.emplace(io, *proxy);
    control->start();
  }
  asio::signal_set stop(io, SIGINT, SIGTERM);
  stop.async_wait([&](const boost::system::error_code& ec, int) {
    if (ec) return;
    say("stats " + proxy->stats().dump());
    proxy->stop();
    io.stop();
  });
  asio::signal_set user(io, SIGUSR1, SIGUSR2);
  std::function<void()> wait_user = [&] {
    user.async_wait([&](const boost::system::error_code& ec, int sig) {
      if (ec) return;
      if (sig == SIGUSR2) {
        say("stats " + proxy->stats().dump());
      } else if (o.signal_outage) {
        proxy->outage_now(*o.signal_outage, o.signal_up, o.signal_down);
        char text[96];
        std::snprintf(text, sizeof text, "outage %s %.3f s from t=%.3f",
                      o.signal_up && o.signal_down ? "both"
                      : o.signal_up                ? "up"
                                                   : "down",
                      *o.signal_outage, proxy->now());
        say(text);
      } else {
        say("SIGUSR1 ignored: no --signal-outage");
      }
      wait_user();
    });
  };
  wait_user();
  io.run();
  return 0;
}
