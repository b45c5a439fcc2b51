// testbed-server: the command server. Streams references over UDP to robot daemons,
// relays leaders' states to followers, runs experiments, serves the JSON API.
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/thread_pool.hpp>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/cli.h"
#include "db/store.h"
#include "db/writer.h"
#include "scenario/scenario.h"
#include "server/access_policy.h"
#include "server/api.h"
#include "server/auth_token.h"
#include "server/bind_error.h"
#include "server/http_server.h"
#include "server/hub.h"
#include "server/scenario_api.h"
#include "server/static_files.h"
#include "server/store_api.h"
#include "server/telemetry.h"
#include "server/websocket_session.h"

namespace {

namespace asio = boost::asio;
using namespace testbed;

constexpr const char* kFooter =
    "Port 0 picks a free port; the ports taken are printed on stdout, with the dashboard's\n"
    "address and its token (http://127.0.0.1:PORT/#token=...).\n"
    "Without --key the server binds only loopback addresses; with it every UDP datagram is\n"
    "signed and verified (docs/protocol.md, Authentication).\n"
    "Signals: SIGUSR1 E-STOPs every daemon (as POST /api/estop) and goes on serving;\n"
    "SIGINT/SIGTERM stop the running experiment (a controlled STOP, not an E-STOP), wait up\n"
    "to 1 s for the daemons' ACKs, then exit. testbed-estop E-STOPs over UDP, without HTTP.\n"
    "Exit codes: 0 stopped by SIGINT/SIGTERM, 1 runtime failure (among them a port in use,\n"
    "most often by another testbed-server: the message names the socket, UDP or HTTP, its\n"
    "address and port), 2 bad usage.";

struct Options {
  std::string bind = "127.0.0.1";
  int udp_port = 47800, http_port = 8080;
  double time_scale = 1;
  std::string run;
  std::string db = "testbed.db";
  double ws_rate = 20;
  std::string web = TESTBED_WEB_DIR;
  std::string scenarios = TESTBED_SCENARIO_DIR;
  std::string token_file;  // empty: default_token_path(db), created if missing
  std::vector<std::string> allowed_origins;
  std::string key;  // --key FILE; empty: none
  bool quiet = false;
  int db_max_pages = 0;  // --db-max-pages N (tests, not in the usage): a store full at N pages
};

void add_options(CLI::App& app, Options& o) {
  cli::setup(app, kFooter);
  const auto port = cli::whole_in(0, 65535, "expected a port 0..65535");
  app.add_option("--bind", o.bind, "the address both sockets bind")
      ->type_name("ADDRESS")
      ->capture_default_str();
  app.add_option("--udp-port", o.udp_port, "the UDP port of the robots' protocol")
      ->type_name("PORT")
      ->check(port)
      ->capture_default_str();
  app.add_option("--http-port", o.http_port, "the HTTP port of the API and the dashboard")
      ->type_name("PORT")
      ->check(port)
      ->capture_default_str();
  app.add_option("--time-scale", o.time_scale,
                 "runs experiments S times faster than wall time (simulated plants only)")
      ->type_name("S")
      ->check(cli::number_in(std::nextafter(0.0, 1.0), 1000, "expected a number in (0, 1000]"))
      ->capture_default_str();
  app.add_option("--run", o.run,
                 "creates the experiment and starts it once every daemon it names is connected")
      ->type_name("SCENARIO.json");
  app.add_option("--db", o.db, "records every experiment (in the working directory by default)")
      ->type_name("FILE")
      ->capture_default_str();
  app.add_option("--ws-rate", o.ws_rate,
                 "snapshots per second on the WebSocket feed GET /ws (1..100)")
      ->type_name("HZ")
      ->check(cli::number_in(1, 100, "expected a rate in [1, 100] Hz"))
      ->capture_default_str();
  app.add_option("--web", o.web, "the dashboard served at / (default: web/ of the source tree)")
      ->type_name("DIR");
  app.add_option("--scenarios", o.scenarios,
                 "the scenario files the dashboard offers (default: scenarios/ of the source tree)")
      ->type_name("DIR");
  app.add_option("--token-file", o.token_file,
                 "the bearer token every change over HTTP needs (docs/api.md); the file must "
                 "exist, readable by its owner only. Default: testbed.token beside --db (in the "
                 "working directory for :memory:), made with a new random token if missing")
      ->type_name("FILE");
  cli::repeatable(
      app.add_option("--allow-origin", o.allowed_origins,
                     "also let pages from ORIGIN (http://host:port) open /ws (repeatable)")
          ->type_name("ORIGIN"));
  app.add_option("--key", o.key,
                 "the lab key (readable by its owner only, at least 32 bytes): every UDP datagram "
                 "is signed and verified. Without it the server binds only loopback addresses")
      ->type_name("FILE");
  app.add_flag("--quiet", o.quiet, "no progress lines on stderr");
  // Tests only: a store full at N pages. Hidden, so CLI11 would not name it in a message.
  app.add_option_function<std::string>(
         "--db-max-pages",
         [&o](const std::string& v) {
           const auto r = std::from_chars(v.data(), v.data() + v.size(), o.db_max_pages);
           if (r.ec != std::errc() || r.ptr != v.data() + v.size() || o.db_max_pages < 1)
             throw cli::UsageError("--db-max-pages: expected a whole number of pages >= 1 (got '" +
                                   v + "')");
         })
      ->group("");
}

// What CLI11 cannot see: --bind an address, and a non-loopback one only with a key.
void check_options(const Options& o) {
  boost::system::error_code ec;
  const auto addr = asio::ip::make_address(o.bind, ec);
  if (ec) throw cli::UsageError("--bind: not an IP address: '" + o.bind + "'");
  if (!addr.is_loopback() && o.key.empty())
    throw cli::UsageError("--bind " + o.bind +
                          ": a non-loopback address needs --key FILE (UDP datagrams are "
                          "authenticated only with a key)");
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "testbed-server: the command server. Streams references over UDP to robot daemons, "
      "relays leaders' states to followers, runs experiments, serves the JSON API and "
      "the dashboard.",
      "testbed-server"};
  add_options(app, o);
  std::optional<scenario::Scenario> run;
  std::optional<protocol::AuthKey> key;
  try {
    app.parse(argc, argv);
    check_options(o);
    if (!o.key.empty()) key = protocol::load_key_file(o.key);
    if (!o.run.empty()) run = scenario::load_scenario_file(o.run);
  } catch (const CLI::Error& e) {
    return cli::exit(app, e);
  } catch (const scenario::ScenarioError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const protocol::KeyFileError& e) {
    std::fprintf(stderr, "testbed-server: --key: %s\n", e.what());
    return 2;
  }

  // The store; the writer thread records everything from here on. Experiments a dead
  // server left running are marked aborted once this one has its ports (below): a second
  // server started by mistake must not abort the first one's experiment (issue 12.15a).
  std::unique_ptr<db::Writer> writer;
  std::optional<db::Store> catalog;
  try {
    catalog.emplace(db::Store::open(o.db));
    writer =
        std::make_unique<db::Writer>(o.db, db::WriterOptions{.max_page_count = o.db_max_pages});
  } catch (const db::DbError& e) {
    std::fprintf(stderr, "testbed-server: --db %s: %s\n", o.db.c_str(), e.what());
    return 1;
  }

  // The token, before anything listens: every change over HTTP needs it.
  std::shared_ptr<const server::AccessPolicy> access;
  std::string token;
  try {
    const server::TokenFile tf =
        o.token_file.empty() ? server::load_or_create_token(server::default_token_path(o.db))
                             : server::load_token(o.token_file);
    token = tf.token;
    const std::string where = std::filesystem::absolute(tf.path).string();
    access = std::make_shared<const server::AccessPolicy>(
        server::AccessConfig{tf.token, where, o.allowed_origins});
    if (!o.quiet)
      std::fprintf(stderr, "testbed-server: token in %s%s (changes over HTTP need it)\n",
                   where.c_str(), tf.created ? ", new" : "");
  } catch (const server::TokenError& e) {
    std::fprintf(stderr, "testbed-server: %s\n", e.what());
    return 1;
  } catch (const std::invalid_argument& e) {  // a bad --allow-origin
    std::fprintf(stderr, "testbed-server: %s\n", e.what());
    return 2;
  }

  asio::io_context io;
  const auto addr = asio::ip::make_address(o.bind);
  server::HubConfig hc;
  hc.udp = {addr, static_cast<unsigned short>(o.udp_port)};
  hc.time_scale = o.time_scale;
  hc.verbose = !o.quiet;
  hc.store = writer.get();
  hc.catalog = &*catalog;
  hc.auth.key = std::move(key);
  hc.auth.verbose = !o.quiet;
  // Store reads, request parsing and the catalog's inserts for the HTTP API, off the io
  // thread (it streams to the robots).
  asio::thread_pool queries(2);
  hc.workers = &queries;
  std::optional<server::Hub> hub;
  server::Router router;
  std::shared_ptr<server::Telemetry> telemetry;  // the dashboard's feed, GET /ws
  std::optional<server::HttpServer> http;
  std::optional<server::StoreApi> store_api;
  try {
    hub.emplace(io, hc);
    server::add_api_routes(router, *hub, &io, &queries);
    store_api.emplace(server::StoreApi{io, queries, o.db, *writer, *hub});
    server::add_store_routes(router, *store_api);
    server::add_scenario_routes(router, o.scenarios, &queries);
    const server::StaticFiles web{o.web,
                                  std::filesystem::path(o.web) / "node_modules" / "uplot" / "dist"};
    if (const std::string missing = server::check_static_files(web); !missing.empty() && !o.quiet)
      std::fprintf(stderr, "testbed-server: %s\n", missing.c_str());
    server::add_static_routes(router, web);
    server::TelemetryConfig tc;
    tc.rate_hz = o.ws_rate;
    telemetry = std::make_shared<server::Telemetry>(
        io, tc, [&] { return hub->snapshot(); }, [&] { return hub->current_experiment(); });
    hub->on_event([weak = std::weak_ptr(telemetry)](const nlohmann::json& event) {
      if (const auto t = weak.lock()) t->publish_event(event);
    });
    router.upgrade("/ws",
                   server::guard_upgrade(access, server::websocket_upgrade_handler(telemetry)));
    server::add_telemetry_routes(router, telemetry, [&](auto& a) { hub->state_arrivals(a); });
    router.guard(server::route_guard(access));
    http.emplace(io, asio::ip::tcp::endpoint(addr, static_cast<unsigned short>(o.http_port)),
                 router, server::HttpLimits{}, &queries);
  } catch (const server::BindError& e) {  // a port taken, most often by another server
    std::fprintf(stderr, "testbed-server: %s\n", e.what());
    return 1;
  } catch (const boost::system::system_error& e) {
    std::fprintf(stderr, "testbed-server: cannot listen on %s: %s\n", o.bind.c_str(),
                 e.code().message().c_str());
    return 1;
  }
  try {
    const int aborted = catalog->mark_unfinished_aborted(server::unix_now());
    if (!o.quiet)
      std::fprintf(stderr, "testbed-server: store %s: %lld experiments%s\n", o.db.c_str(),
                   static_cast<long long>(catalog->count_experiments()),
                   aborted ? (", " + std::to_string(aborted) +
                              " left unfinished by a previous server marked aborted")
                                 .c_str()
                           : "");
  } catch (const db::DbError& e) {
    std::fprintf(stderr, "testbed-server: --db %s: %s\n", o.db.c_str(), e.what());
    return 1;
  }
  if (!o.quiet)
    std::fprintf(stderr, "testbed-server: UDP %s\n",
                 o.key.empty() ? "unsigned (no --key: loopback only)"
                               : ("signed and verified with the key of " + o.key).c_str());
  // Said even with --quiet: what any local process can do to the robots (README, "Who may
  // move a robot"; docs/protocol.md, "Who is a robot").
  if (o.key.empty())
    std::fprintf(stderr,
                 "testbed-server: without --key any local process can send this server datagrams "
                 "and say HELLO as a robot: it can take a robot name that no daemon holds (one not "
                 "claimed yet, or one whose daemon has exited), and then it receives that robot's "
                 "commands and drives its followers. It cannot take a name from a daemon whose "
                 "socket is still open, even a stopped or silent one. Give the server and every "
                 "daemon --key FILE to accept only holders of the lab key.\n");
  if (const int rb = hub->udp_receive_buffer(); rb < server::UdpEndpoint::kReceiveBuffer)
    std::fprintf(stderr,
                 "testbed-server: UDP receive buffer %d KiB, not the %d KiB asked: the kernel's "
                 "net.core.rmem_max caps it (as root: sysctl -w net.core.rmem_max=%d)\n",
                 rb / 1024, server::UdpEndpoint::kReceiveBuffer / 1024,
                 server::UdpEndpoint::kReceiveBuffer);
  hub->start();
  telemetry->start();
  http->start();
  std::printf("testbed-server: UDP %s:%u, HTTP http://%s:%u/api/robots\n", o.bind.c_str(),
              hub->udp_port(), o.bind.c_str(), http->port());
  // The one place the token is printed: the page takes it from the address (like Jupyter).
  const std::string host = addr.is_unspecified() ? "127.0.0.1"
                           : addr.is_v6()        ? "[" + addr.to_string() + "]"
                                                 : addr.to_string();
  std::printf("testbed-server: dashboard: http://%s:%u/#token=%s\n", host.c_str(), http->port(),
              token.c_str());
  std::fflush(stdout);
  if (run) {
    hub->create_experiment(std::move(*run), true, "", [](const server::CommandResult& r) {
      if (!r.ok()) std::fprintf(stderr, "testbed-server: --run: %s\n", r.body.dump().c_str());
    });
  }

  // SIGUSR1: E-STOP, as POST /api/estop (for a lab whose HTTP is unreachable).
  asio::signal_set estop_signal(io, SIGUSR1);
  std::function<void()> wait_estop = [&] {
    estop_signal.async_wait([&](const boost::system::error_code& ec, int) {
      if (ec) return;
      hub->estop("SIGUSR1");
      wait_estop();
    });
  };
  wait_estop();
  asio::signal_set signals(io, SIGINT, SIGTERM);
  signals.async_wait([&](const boost::system::error_code& ec, int) {
    if (ec) return;
    hub->shutdown([&] {
      estop_signal.cancel();
      http->stop();
      telemetry->stop();
      io.stop();
    });
  });
  io.run();
  queries.join();
  writer.reset();  // commits what is queued
  return 0;
}
