// WebSocket fan-out clients for bench/fanout.sh (issue 5): N Boost.Beast clients on one
// io_context (one thread) connect to ws://HOST:PORT/ws, wait until each has its hello,
// let WARMUP seconds pass (the hellos carry 10 s of history: megabytes), then count for
// SECONDS the snapshots and bytes each one receives.
//   bench-ws-fanout --port P [--host 127.0.0.1] [--clients 10] [--seconds 10] [--warmup 1]
// When counting begins it prints the line "counting" on stdout (the script starts its CPU
// window there); at the end, `key=value` lines: per-client snapshots/s (median, min, max,
// and every client's), bytes/s, events and their kinds, and the age of the snapshots on
// arrival (client wall clock minus the snapshot's t_wall: build, serialization, fan-out,
// the kernel and this client's own turn; one host, so one clock). Messages are told
// apart by their ends, without parsing them: the server dumps snapshot and event objects
// with sorted keys, so they end with "type":"snapshot"} or "type":"event"}; hello starts
// with {"type":"hello". Exit 1 when a client fails or is refused (503), 2 for bad usage.
#include <algorithm>
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "common/cli.h"

namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using asio::ip::tcp;
using Clock = std::chrono::steady_clock;

double wall_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// What every client shares: whether the window is open, and how many are ready.
struct Window {
  bool counting = false;
  int ready = 0;   // clients that got their hello
  int failed = 0;  // clients that could not connect or lost the connection in the window
};

class Client : public std::enable_shared_from_this<Client> {
 public:
  Client(asio::io_context& io, Window& window, int index)
      : ws_(io), window_(window), index_(index) {
    ws_.read_message_max(256 << 20);  // hello: up to 200 snapshots of 100 robots
  }

  void start(const tcp::endpoint& server, const std::string& host) {
    host_ = host;
    beast::get_lowest_layer(ws_).async_connect(
        server, [self = shared_from_this()](beast::error_code ec) { self->on_connect(ec); });
  }

  void close() {
    closed_ = true;
    beast::error_code ec;
    beast::get_lowest_layer(ws_).socket().close(ec);
  }

  std::uint64_t snapshots = 0, snapshot_bytes = 0, events = 0, bytes = 0;  // in the window
  std::vector<double> ages_us;                       // of the snapshots in the window
  std::map<std::string, std::uint64_t> event_kinds;  // in the window

 private:
  void on_connect(beast::error_code ec) {
    if (ec) return fail("connect", ec);
    ws_.async_handshake(
        host_, "/ws", [self = shared_from_this()](beast::error_code e) { self->on_handshake(e); });
  }
  void on_handshake(beast::error_code ec) {
    if (ec) return fail("handshake", ec);
    read();
  }
  void read() {
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t n) {
      self->on_read(ec, n);
    });
  }
  void on_read(beast::error_code ec, std::size_t n) {
    if (ec) return fail("read", ec);
    const auto data = buffer_.cdata();
    const std::string_view m(static_cast<const char*>(data.data()), data.size());
    if (!hello_) {
      if (!m.starts_with(R"({"type":"hello")")) return fail("first message is not hello", {});
      hello_ = true;
      ++window_.ready;
    } else if (window_.counting) {
      if (m.ends_with(R"("type":"snapshot"})")) {
        ++snapshots;
        snapshot_bytes += n;
        if (const auto at = m.find(R"("t_wall":)"); at != std::string_view::npos)
          ages_us.push_back((wall_s() - std::strtod(m.data() + at + 9, nullptr)) * 1e6);
      } else {
        ++events;
        constexpr std::string_view kKind = R"("kind":")";
        if (const auto at = m.find(kKind); at != std::string_view::npos) {
          const auto from = at + kKind.size();
          ++event_kinds[std::string(m.substr(from, m.find('"', from) - from))];
        }
      }
      bytes += n;
    }
    buffer_.consume(buffer_.size());
    read();
  }
  void fail(const char* what, beast::error_code ec) {
    if (closed_) return;
    closed_ = true;
    ++window_.failed;
    std::fprintf(stderr, "bench-ws-fanout: client %d: %s%s%s\n", index_, what, ec ? ": " : "",
                 ec ? ec.message().c_str() : "");
  }

  websocket::stream<beast::tcp_stream> ws_;
  Window& window_;
  int index_;
  std::string host_;
  beast::flat_buffer buffer_;
  bool hello_ = false, closed_ = false;
};

double quantile(std::vector<double> v, double p) {  // nearest rank; 0 if empty
  if (v.empty()) return 0;
  const auto r = static_cast<std::size_t>(std::ceil(p / 100 * static_cast<double>(v.size())));
  const auto at = v.begin() + static_cast<long>(std::clamp<std::size_t>(r, 1, v.size()) - 1);
  std::nth_element(v.begin(), at, v.end());
  return *at;
}

struct Options {
  std::string host = "127.0.0.1";
  int port = 0, clients = 10;
  double seconds = 10, warmup = 1;
};

void add_options(CLI::App& app, Options& o) {
  namespace cli = testbed::cli;
  cli::setup(app, "Exit codes: 0 ok, 1 a client failed, 2 bad usage.");
  app.add_option("--port", o.port, "the server's HTTP port (required)")
      ->type_name("P")
      ->check(cli::whole_in(1, 65535))
      ->required();
  app.add_option("--host", o.host, "the server's address")->capture_default_str();
  app.add_option("--clients", o.clients, "WebSocket clients of GET /ws")
      ->type_name("1..64")
      ->check(cli::whole_in(1, 64))
      ->capture_default_str();
  app.add_option("--seconds", o.seconds, "the counting window [s]")
      ->type_name("S")
      ->check(cli::number_in(std::nextafter(0.0, 1.0), 3600, "expected seconds in (0, 3600]"))
      ->capture_default_str();
  app.add_option("--warmup", o.warmup, "before the window [s]")
      ->type_name("S")
      ->check(cli::number_in(0, 60, "expected seconds in [0, 60]"))
      ->capture_default_str();
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"bench-ws-fanout: Beast clients of GET /ws counting the snapshots they receive.",
               "bench-ws-fanout"};
  add_options(app, o);
  beast::error_code ec;
  asio::ip::address host;
  try {
    app.parse(argc, argv);
    host = asio::ip::make_address(o.host, ec);
    if (ec) throw testbed::cli::UsageError("--host: " + ec.message());
  } catch (const CLI::Error& e) {
    return testbed::cli::exit(app, e);
  }
  asio::io_context io;
  const tcp::endpoint server(host, static_cast<unsigned short>(o.port));

  Window window;
  std::vector<std::shared_ptr<Client>> clients;
  for (int i = 0; i < o.clients; ++i) {
    clients.push_back(std::make_shared<Client>(io, window, i + 1));
    clients.back()->start(server, o.host);
  }

  // Until every client has its hello (at most 30 s), then the warm-up, then the window.
  asio::steady_timer timer(io);
  const auto connect_deadline = Clock::now() + std::chrono::seconds(30);
  Clock::time_point t0{}, t1{};
  auto finish = [&] {
    window.counting = false;
    t1 = Clock::now();
    for (auto& c : clients) c->close();
  };
  std::function<void(beast::error_code)> wait_ready = [&](beast::error_code e) {
    if (e) return;
    if (window.failed) return finish();
    if (window.ready < o.clients) {
      if (Clock::now() > connect_deadline) {
        std::fprintf(stderr, "bench-ws-fanout: only %d of %d clients got hello in 30 s\n",
                     window.ready, o.clients);
        ++window.failed;
        return finish();
      }
      timer.expires_after(std::chrono::milliseconds(10));
      return timer.async_wait(wait_ready);
    }
    timer.expires_after(
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.warmup)));
    timer.async_wait([&](beast::error_code e2) {
      if (e2) return;
      window.counting = true;
      t0 = Clock::now();
      std::printf("counting\n");
      std::fflush(stdout);
      timer.expires_at(t0 + std::chrono::duration_cast<Clock::duration>(
                                std::chrono::duration<double>(o.seconds)));
      timer.async_wait([&](beast::error_code e3) {
        if (!e3) finish();
      });
    });
  };
  wait_ready({});
  io.run();
  if (window.failed) return 1;

  const double dt = std::chrono::duration<double>(t1 - t0).count();
  std::vector<double> rates, ages;
  std::uint64_t snapshots = 0, snapshot_bytes = 0, bytes = 0, events = 0;
  std::map<std::string, std::uint64_t> kinds;
  for (const auto& c : clients) {
    rates.push_back(static_cast<double>(c->snapshots) / dt);
    snapshots += c->snapshots;
    snapshot_bytes += c->snapshot_bytes;
    bytes += c->bytes;
    events += c->events;
    ages.insert(ages.end(), c->ages_us.begin(), c->ages_us.end());
    for (const auto& [kind, n] : c->event_kinds) kinds[kind] += n;
  }
  std::printf("clients=%d\nseconds=%.3f\nsnapshots=%llu\n", o.clients, dt,
              static_cast<unsigned long long>(snapshots));
  std::printf("snapshots_per_s_median=%.3f\nsnapshots_per_s_min=%.3f\nsnapshots_per_s_max=%.3f\n",
              quantile(rates, 50), *std::min_element(rates.begin(), rates.end()),
              *std::max_element(rates.begin(), rates.end()));
  std::printf(
      "snapshots_per_s_total=%.3f\nbytes_per_s_total=%.0f\nsnapshot_bytes_mean=%.0f\n",
      static_cast<double>(snapshots) / dt, static_cast<double>(bytes) / dt,
      snapshots ? static_cast<double>(snapshot_bytes) / static_cast<double>(snapshots) : 0.0);
  std::printf("events=%llu\nage_p50_us=%.1f\nage_p99_us=%.1f\nage_max_us=%.1f\n",
              static_cast<unsigned long long>(events), quantile(ages, 50), quantile(ages, 99),
              quantile(ages, 100));
  std::printf("event_kinds=");
  for (auto it = kinds.begin(); it != kinds.end(); ++it)
    std::printf("%s%s:%llu", it == kinds.begin() ? "" : ",", it->first.c_str(),
                static_cast<unsigned long long>(it->second));
  std::printf("\nper_client_snapshots_per_s=");
  for (std::size_t i = 0; i < rates.size(); ++i) std::printf("%s%.2f", i ? "," : "", rates[i]);
  std::printf("\n");
  return 0;
}
