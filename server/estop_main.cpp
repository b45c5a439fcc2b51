// testbed-estop: E-STOP without HTTP. Sends ESTOP (sender protocol::kOperatorId) over UDP
// to the server, which E-STOPs every daemon it has and reports how many acknowledged,
// and/or straight to daemons (for when the server is gone), which ACK it themselves. Resent
// until answered; docs/protocol.md, "E-STOP without HTTP".
#include <poll.h>

#include <array>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <charconv>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "common/cli.h"
#include "protocol/auth.h"
#include "protocol/clock.h"
#include "protocol/messages.h"
#include "protocol/sealed_channel.h"

namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace testbed;

constexpr const char* kFooter =
    "--server E-STOPs every daemon the server has, as POST /api/estop does, and reports how\n"
    "many acknowledged; --robot goes straight to a daemon, at the UDP port it printed at\n"
    "start (\"UDP port N\") or was given with testbed-robot --port, and works with the\n"
    "server gone. With both, both are done.\n"
    "Exit codes: 0 every target answered and every robot acknowledged; 1 a target did not\n"
    "answer in time, or the server reports robots that did not acknowledge; 2 bad usage.";

struct Options {
  std::optional<std::string> server;
  std::vector<std::string> robots;
  std::string key;
  double timeout = 5;
  bool quiet = false;
};

void add_options(CLI::App& app, Options& o) {
  cli::setup(app, kFooter);
  app.add_option_function<std::string>(
         "--server", [&o](const std::string& v) { o.server = v; },
         "the server's UDP port (default 127.0.0.1:47800 when no --robot is given)")
      ->type_name("HOST:PORT");
  cli::repeatable(
      app.add_option_function<std::vector<std::string>>(
             "--robot",
             [&o](const std::vector<std::string>& lists) {
               for (const std::string& list : lists)
                 for (std::size_t start = 0; start <= list.size();) {
                   const std::size_t comma = std::min(list.find(',', start), list.size());
                   if (comma == start)
                     throw cli::UsageError("--robot: empty HOST:PORT in '" + list + "'");
                   o.robots.push_back(list.substr(start, comma - start));
                   start = comma + 1;
                 }
             },
             "a daemon's UDP port, straight (works with the server gone); repeatable, or a "
             "comma-separated list")
          ->type_name("HOST:PORT[,HOST:PORT...]"));
  app.add_option("--key", o.key,
                 "the lab key, when the lab has one (the server's and daemons' --key): the ESTOP "
                 "is signed and the answers verified. Unsigned, a lab with a key drops it")
      ->type_name("FILE");
  app.add_option("--timeout", o.timeout, "give up after S seconds (0.1..60)")
      ->type_name("S")
      ->check(cli::number_in(0.1, 60, "expected seconds in [0.1, 60]"))
      ->capture_default_str();
  app.add_flag("--quiet", o.quiet, "no line per robot estopped");
}

udp::endpoint resolve(asio::io_context& io, const std::string& flag, const std::string& hostport) {
  const auto colon = hostport.rfind(':');
  int port = 0;
  const char* p = hostport.data() + (colon == std::string::npos ? 0 : colon + 1);
  const auto r = std::from_chars(p, hostport.data() + hostport.size(), port);
  if (colon == std::string::npos || colon == 0 || r.ec != std::errc() ||
      r.ptr != hostport.data() + hostport.size() || port < 1 || port > 65535)
    throw cli::UsageError(flag + ": expected HOST:PORT with a port 1..65535 (got '" + hostport +
                          "')");
  udp::resolver res(io);
  boost::system::error_code ec;
  auto results = res.resolve(udp::v4(), hostport.substr(0, colon), std::to_string(port), ec);
  if (ec || results.empty())
    throw cli::UsageError(flag + ": cannot resolve '" + hostport.substr(0, colon) + "'");
  return *results.begin();
}

// One place an ESTOP goes, and what came back.
struct Target {
  bool is_server = false;
  std::string name;  // as given
  udp::endpoint endpoint;
  bool answered = false;  // anything back (the server's first report)
  bool done = false;      // the robot's ACK, or the server's final report
  protocol::EstopReport report;
  std::int64_t next_send_ns = 0;
  std::int64_t done_ns = 0;
};

// Resend cadence: until a first answer, then (the server only) while its round runs, in
// case the final report is lost (the server answers a resend from what it remembers).
constexpr std::int64_t kResendNs = 100'000'000;
constexpr std::int64_t kResendAnsweredNs = 500'000'000;

class Estopper {
 public:
  Estopper(asio::io_context& io, std::vector<Target> targets, std::optional<protocol::AuthKey> key)
      : socket_(io), targets_(std::move(targets)), channel_(std::move(key)) {
    socket_.open(udp::v4());
    socket_.bind(udp::endpoint(udp::v4(), 0));
    socket_.non_blocking(true);
  }

  // Sends and listens until every target is done or `deadline_ns`.
  void run(std::int64_t deadline_ns) {
    for (;;) {
      const std::int64_t now = protocol::monotonic_ns();
      std::int64_t wake = deadline_ns;
      bool all_done = true;
      for (Target& t : targets_) {
        if (t.done) continue;
        all_done = false;
        if (t.next_send_ns <= now) {
          send(t);
          t.next_send_ns = now + (t.answered ? kResendAnsweredNs : kResendNs);
        }
        wake = std::min(wake, t.next_send_ns);
      }
      if (all_done || now >= deadline_ns) return;
      pollfd pfd{socket_.native_handle(), POLLIN, 0};
      ::poll(&pfd, 1, static_cast<int>(std::max<std::int64_t>(1, (wake - now) / 1'000'000)));
      receive();
    }
  }
  const std::vector<Target>& targets() const { return targets_; }
  protocol::AuthCounts counts() const { return channel_.counts(); }

 private:
  void send(const Target& t) {
    std::array<std::uint8_t, protocol::kMaxDatagram> buf{};
    const auto sealed = channel_.seal(protocol::kOperatorId, protocol::Estop{}, buf,
                                      protocol::monotonic_ns(), protocol::wall_ns());
    boost::system::error_code ec;
    if (!sealed.bytes.empty())
      socket_.send_to(asio::buffer(sealed.bytes.data(), sealed.bytes.size()), t.endpoint, 0, ec);
  }

  void receive() {
    for (;;) {
      udp::endpoint from;
      boost::system::error_code ec;
      const std::size_t n = socket_.receive_from(asio::buffer(rx_), from, 0, ec);
      if (ec) return;  // would block (or an ICMP error of a closed port: try on)
      const protocol::SealedChannel::Opened v = channel_.open({rx_.data(), n}, protocol::wall_ns());
      if (!v.ok()) continue;
      const protocol::Decoded d = protocol::decode(v.payload);
      if (!d.ok()) continue;
      for (Target& t : targets_) {
        if (t.done || t.endpoint != from) continue;
        if (const auto* r = std::get_if<protocol::EstopReport>(&d.message); r && t.is_server) {
          t.answered = true;
          t.report = *r;
          t.done = r->done != 0;
        } else if (const auto* a = std::get_if<protocol::Ack>(&d.message);
                   a && !t.is_server && a->acked_type == protocol::MsgType::kEstop) {
          t.answered = t.done = true;
        }
        if (t.done) t.done_ns = protocol::monotonic_ns();
      }
    }
  }

  udp::socket socket_;
  std::vector<Target> targets_;
  protocol::SealedChannel channel_;
  std::array<std::uint8_t, 2048> rx_{};
};

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"testbed-estop: E-STOPs robots without HTTP, over the testbed's UDP protocol.",
               "testbed-estop"};
  add_options(app, o);
  asio::io_context io;
  std::vector<Target> targets;
  std::optional<protocol::AuthKey> key;
  try {
    app.parse(argc, argv);
    if (!o.server && o.robots.empty()) o.server = "127.0.0.1:47800";
    if (!o.key.empty()) key = protocol::load_key_file(o.key);
    if (o.server)
      targets.push_back(
          {true, *o.server, resolve(io, "--server", *o.server), false, false, {}, 0, 0});
    for (const std::string& r : o.robots)
      targets.push_back({false, r, resolve(io, "--robot", r), false, false, {}, 0, 0});
  } catch (const CLI::Error& e) {
    return cli::exit(app, e);
  } catch (const protocol::KeyFileError& e) {
    std::fprintf(stderr, "testbed-estop: --key: %s\n", e.what());
    return 2;
  }

  const bool keyed = key.has_value();
  const std::int64_t t0 = protocol::monotonic_ns();
  std::optional<Estopper> estopper;
  try {
    estopper.emplace(io, std::move(targets), std::move(key));
  } catch (const boost::system::system_error& e) {
    std::fprintf(stderr, "testbed-estop: cannot open a UDP socket: %s\n", e.what());
    return 1;
  }
  estopper->run(t0 + static_cast<std::int64_t>(o.timeout * 1e9));

  bool ok = true;
  long long estopped = 0;
  for (const Target& t : estopper->targets()) {
    const double ms = (t.done_ns - t0) * 1e-6;
    if (t.is_server && t.done) {
      estopped += t.report.acked;
      const bool all = t.report.acked == t.report.robots;
      ok = ok && all;
      std::fprintf(all ? stdout : stderr,
                   "testbed-estop: server %s: %u of %u robots acknowledged the ESTOP (%.0f ms)%s\n",
                   t.name.c_str(), t.report.acked, t.report.robots, ms,
                   all ? "" : "; the others may still move: check them");
    } else if (t.is_server) {
      ok = false;
      std::fprintf(stderr, "testbed-estop: server %s: %s within %.1f s%s\n", t.name.c_str(),
                   t.answered ? "the daemons' acknowledgements not all in" : "no answer", o.timeout,
                   t.answered ? ""
                   : keyed    ? " (not running there, or its --key differs)"
                              : " (not running there, or it has a --key: give it with --key)");
    } else if (t.done) {
      ++estopped;
      if (!o.quiet)
        std::printf("testbed-estop: robot %s: estopped (%.0f ms)\n", t.name.c_str(), ms);
    } else {
      ok = false;
      std::fprintf(stderr, "testbed-estop: robot %s: no answer within %.1f s%s\n", t.name.c_str(),
                   o.timeout,
                   keyed ? " (no daemon there, or its --key differs)"
                         : " (no daemon there, or it has a --key: give it with --key)");
    }
  }
  const protocol::AuthCounts c = estopper->counts();
  if (c[protocol::AuthResult::kNoKey] > 0)
    std::fprintf(stderr,
                 "testbed-estop: %llu answers were signed and dropped: give the lab's --key\n",
                 static_cast<unsigned long long>(c[protocol::AuthResult::kNoKey]));
  std::printf("testbed-estop: %lld robot%s estopped\n", estopped, estopped == 1 ? "" : "s");
  return ok ? 0 : 1;
}
