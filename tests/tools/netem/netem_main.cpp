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

#include "common/cli.h"
#include "tests/tools/netem/netem_proxy.h"

namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace testbed::netem;

constexpr const char* kFooter =
    "Daemons send to --listen (port 0: a free one, printed on stdout); the proxy forwards\n"
    "to --server from one socket per daemon. Loopback addresses only.\n"
    "--up / --down / --both choose the direction the options after them set (default both):\n"
    "up is daemon -> server, down is server -> daemon. The options take effect in the order\n"
    "given.\n"
    "--stdin: commands on stdin, one a line: 'outage SECONDS [up|down|both]', 'stats'.\n"
    "SIGUSR2 prints the statistics; SIGTERM / SIGINT print them and exit 0.\n"
    "Exit codes: 0 stopped by a signal, 1 runtime failure, 2 bad usage.";

using testbed::cli::UsageError;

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

// What the command line sets, in its order: a direction flag applies to the options after it.
struct Given {
  bool up = true, down = true, have_listen = false, have_server = false;
};

void add_options(CLI::App& app, Options& o, Given& g) {
  testbed::cli::setup(app, kFooter);
  auto set = [&o, &g](auto&& apply) {
    if (g.up) apply(o.proxy.up);
    if (g.down) apply(o.proxy.down);
  };
  // An option whose callback runs when it is parsed (the order matters here).
  auto value = [&app](const std::string& flag, const std::string& help, const std::string& type,
                      std::function<void(const std::string&)> to) {
    app.add_option_function<std::string>(flag, std::move(to), help)
        ->type_name(type)
        ->trigger_on_parse();
  };
  auto direction = [&app, &g](const std::string& flag, const std::string& help, bool up,
                              bool down) {
    app.add_flag_callback(
           flag, [&g, up, down] { g.up = up, g.down = down; }, help)
        ->trigger_on_parse();
  };
  auto percent = [](const std::string& flag, const std::string& v) {
    const double p = number(flag, v);
    if (p < 0 || p > 100)
      throw UsageError(flag + ": expected a percentage in [0, 100] (got " + v + ")");
    return p / 100;
  };
  auto millis = [](const std::string& flag, const std::string& v) {
    const double ms = number(flag, v);
    if (ms < 0) throw UsageError(flag + ": expected milliseconds >= 0 (got " + v + ")");
    return ms / 1e3;
  };
  value("--listen", "where daemons send (port 0: a free one, printed on stdout); required",
        "127.0.0.1:PORT", [&o, &g](const std::string& v) {
          o.proxy.listen = endpoint("--listen", v), g.have_listen = true;
        });
  value("--server", "the server the proxy forwards to; required", "127.0.0.1:PORT",
        [&o, &g](const std::string& v) {
          o.proxy.server = endpoint("--server", v), g.have_server = true;
        });
  value("--seed", "the seed of the impairments' random draws", "N", [&o](const std::string& v) {
    const double s = number("--seed", v);
    if (s < 0 || s != std::floor(s) || s > 9e15)
      throw UsageError("--seed: expected a whole number >= 0");
    o.proxy.seed = static_cast<std::uint64_t>(s);
  });
  direction("--up", "the options after it set daemon -> server only", true, false);
  direction("--down", "the options after it set server -> daemon only", false, true);
  direction("--both", "the options after it set both directions (the default)", true, true);
  value("--loss", "datagrams dropped [%]", "PCT", [=](const std::string& v) {
    const double p = percent("--loss", v);
    set([&](Impairment& m) { m.loss = p; });
  });
  value("--delay", "the delay D of --delay D --jitter J: uniform in D +- J ms", "MS",
        [=](const std::string& v) {
          const double s = millis("--delay", v);
          set([&](Impairment& m) { m.delay = s; });
        });
  value("--jitter", "the jitter J [ms]", "MS", [=](const std::string& v) {
    const double s = millis("--jitter", v);
    set([&](Impairment& m) { m.jitter = s; });
  });
  value("--duplicate", "datagrams sent twice [%]", "PCT", [=](const std::string& v) {
    const double p = percent("--duplicate", v);
    set([&](Impairment& m) { m.duplicate = p; });
  });
  value("--reorder", "datagrams held back by --reorder-gap so that later ones overtake [%]", "PCT",
        [=](const std::string& v) {
          const double p = percent("--reorder", v);
          set([&](Impairment& m) { m.reorder = p; });
        });
  value("--reorder-gap", "how long --reorder holds a datagram back (default 10)", "MS",
        [=](const std::string& v) {
          const double s = millis("--reorder-gap", v);
          set([&](Impairment& m) { m.reorder_gap = s; });
        });
  value("--outage", "drop everything in that window of seconds since start (repeatable)",
        "START_S:DURATION_S", [&o, &g](const std::string& v) {
          Outage out;
          try {
            out = parse_outage(v);
          } catch (const std::invalid_argument& e) {
            throw UsageError(e.what());
          }
          if (g.up) o.proxy.up_outages.push_back(out);
          if (g.down) o.proxy.down_outages.push_back(out);
        });
  value("--signal-outage", "SIGUSR1 starts an outage that long, at once", "DURATION_S",
        [&o, &g](const std::string& v) {
          const double s = number("--signal-outage", v);
          if (s <= 0) throw UsageError("--signal-outage: expected seconds > 0");
          o.signal_outage = s, o.signal_up = g.up, o.signal_down = g.down;
        });
  app.add_flag("--stdin", o.use_stdin, "commands on stdin (below)");
}

// The whole once parsed.
void finish(Options& o, const Given& g) {
  if (!g.have_listen) throw UsageError("--listen 127.0.0.1:PORT is required");
  if (!g.have_server) throw UsageError("--server 127.0.0.1:PORT is required");
  try {
    o.proxy.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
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
  Given given;
  CLI::App app{
      "testbed-netem: a UDP impairment proxy between robot daemons and testbed-server "
      "(loss, delay with jitter, duplication, reordering, outages; per direction, from "
      "a seed).",
      "testbed-netem"};
  add_options(app, o, given);
  try {
    app.parse(argc, argv);
    finish(o, given);
  } catch (const CLI::Error& e) {
    return testbed::cli::exit(app, e);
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
