// testbed-robot: the robot daemon. Runs the controller at a fixed rate against its
// plant (the built-in simulator, or hardware) and reports its state to the server.
#include <algorithm>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/signal_set.hpp>
#include <charconv>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/cli.h"
#include "robot_client/daemon.h"
#include "robot_client/hardware_robot.h"
#include "robot_client/serial_drive.h"
#include "robot_client/sim_drive.h"
#include "scenario/scenario.h"

namespace {

namespace asio = boost::asio;
using namespace testbed;

constexpr const char* kFooter =
    "Runs one robot daemon, or with --fleet N simulated ones named P1..PN, against the\n"
    "command server: testbed-robot --fleet N --name-prefix P --server HOST:PORT [...].\n"
    "--plant hardware:serial:PATH drives a motor board on the serial port PATH (default\n"
    "115200 baud; docs/hardware.md) and needs --robot FILE.json with ticks_per_rev,\n"
    "torque_per_count and max_torque.\n"
    "Exit codes: 0 stopped by SIGINT/SIGTERM, 1 runtime failure, 2 bad usage.";

struct Options {
  std::string name, prefix, server, plant = "sim", robot = "agent1";
  std::string key;  // --key FILE; empty: none
  int control_rate = 100, report_rate = 50, fleet = 0, port = 0;
  bool quiet = false;
};

int to_int(const std::string& flag, const std::string& v, int lo, int hi) {
  int out = 0;
  const auto r = std::from_chars(v.data(), v.data() + v.size(), out);
  if (r.ec != std::errc() || r.ptr != v.data() + v.size() || out < lo || out > hi)
    throw cli::UsageError(flag + ": expected a whole number in " + std::to_string(lo) + ".." +
                          std::to_string(hi) + " (got '" + v + "')");
  return out;
}

void add_options(CLI::App& app, Options& o) {
  cli::setup(app, kFooter);
  app.add_option("--name", o.name, "the agent id it plays (required without --fleet)");
  app.add_option("--server", o.server, "the command server's UDP port (required)")
      ->type_name("HOST:PORT");
  app.add_option("--plant", o.plant, "the simulated plant, or a motor board on a serial port")
      ->type_name("sim|hardware:serial:PATH[,baud=N]")
      ->capture_default_str();
  app.add_option("--robot", o.robot, "the robot's parameters: a built-in robot or a file")
      ->type_name("agent1|agent2|FILE.json")
      ->capture_default_str();
  app.add_option("--control-rate", o.control_rate, "the control loop's rate (1..10000)")
      ->type_name("HZ")
      ->check(cli::whole_in(1, 10000))
      ->capture_default_str();
  app.add_option("--report-rate", o.report_rate, "STATE reports per second (1..1000)")
      ->type_name("HZ")
      ->check(cli::whole_in(1, 1000))
      ->capture_default_str();
  app.add_option("--fleet", o.fleet, "runs N simulated daemons named P1..PN (1..1000)")
      ->type_name("N")
      ->check(cli::whole_in(1, 1000));
  app.add_option("--name-prefix", o.prefix, "the fleet's name prefix")->type_name("P");
  app.add_option("--key", o.key,
                 "the lab key, as the server's (readable by its owner only): every UDP datagram "
                 "is signed and verified (docs/protocol.md, Authentication)")
      ->type_name("FILE");
  app.add_option("--port", o.port,
                 "the UDP port the daemon binds (with --fleet, N..N+count-1), where testbed-estop "
                 "--robot HOST:N reaches it even with the server gone; default a free port, "
                 "printed at start (\"UDP port N\")")
      ->type_name("N")
      ->check(cli::whole_in(0, 65535));
  app.add_flag("--quiet", o.quiet, "no lifecycle lines on stderr");
}

// The combinations CLI11 does not see.
void check_options(const Options& o) {
  if (o.server.empty()) throw cli::UsageError("--server HOST:PORT is required");
  if (o.fleet == 0 && o.name.empty())
    throw cli::UsageError("--name NAME is required (or --fleet N --name-prefix P)");
  if (o.fleet > 0 && o.prefix.empty()) throw cli::UsageError("--fleet needs --name-prefix");
  if (o.fleet > 0 && o.plant != "sim") throw cli::UsageError("--fleet runs simulated robots only");
  if (o.port > 0 && o.port + std::max(o.fleet, 1) - 1 > 65535)
    throw cli::UsageError("--port " + std::to_string(o.port) +
                          ": the fleet's ports would pass 65535");
  if (o.report_rate > o.control_rate)
    throw cli::UsageError("--report-rate cannot exceed --control-rate");
}

asio::ip::udp::endpoint resolve(asio::io_context& io, const std::string& hostport) {
  const auto colon = hostport.rfind(':');
  if (colon == std::string::npos)
    throw cli::UsageError("--server: expected HOST:PORT (got '" + hostport + "')");
  const int port = to_int("--server port", hostport.substr(colon + 1), 1, 65535);
  asio::ip::udp::resolver res(io);
  boost::system::error_code ec;
  auto results = res.resolve(asio::ip::udp::v4(), hostport.substr(0, colon), std::to_string(port), ec);
  if (ec || results.empty())
    throw cli::UsageError("--server: cannot resolve '" + hostport.substr(0, colon) + "'");
  return *results.begin();
}

robot::RobotFile robot_file(const std::string& robot) {
  if (auto p = control::builtin_robot(robot)) return {*p, std::nullopt};
  if (robot.ends_with(".json")) return robot::read_robot_file(robot);
  throw cli::UsageError("--robot: expected agent1, agent2 or a FILE.json (got '" + robot + "')");
}

struct SerialPlant {
  std::string path;
  int baud = 115200;
};

// "hardware:serial:PATH[,baud=N]"
SerialPlant serial_plant(const std::string& plant) {
  const std::string prefix = "hardware:serial:";
  if (!plant.starts_with(prefix))
    throw cli::UsageError("--plant " + plant +
                          ": the hardware drive is hardware:serial:PATH[,baud=N]");
  SerialPlant s;
  std::string rest = plant.substr(prefix.size());
  if (const auto comma = rest.find(','); comma != std::string::npos) {
    const std::string opt = rest.substr(comma + 1);
    rest.resize(comma);
    if (!opt.starts_with("baud="))
      throw cli::UsageError("--plant: unknown serial option '" + opt + "' (expected baud=N)");
    s.baud = to_int("--plant baud", opt.substr(5), 1, 4'000'000);
    if (!robot::supported_baud(s.baud))
      throw cli::UsageError("--plant: " + std::to_string(s.baud) + " is not a termios baud rate");
  }
  if (rest.empty()) throw cli::UsageError("--plant: hardware:serial: needs the port's PATH");
  s.path = rest;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "testbed-robot: the robot daemon. Runs the controller at a fixed rate against its "
      "plant (the built-in simulator, or hardware) and reports its state to the server.",
      "testbed-robot"};
  add_options(app, o);
  asio::io_context io;
  asio::ip::udp::endpoint server;
  control::RobotParams params;
  std::optional<robot::SerialDriveConfig> serial;
  std::optional<protocol::AuthKey> key;
  try {
    app.parse(argc, argv);
    check_options(o);
    if (!o.key.empty()) key = protocol::load_key_file(o.key);
    server = resolve(io, o.server);
    const robot::RobotFile file = robot_file(o.robot);
    params = file.params;
    if (o.plant.starts_with("hardware:")) {
      const SerialPlant port = serial_plant(o.plant);
      if (!file.hardware)
        throw cli::UsageError(
            "--plant hardware needs --robot FILE.json with ticks_per_rev, torque_per_count and "
            "max_torque");
      serial.emplace();
      serial->path = port.path;
      serial->baud = port.baud;
      serial->params = params;
      serial->hardware = *file.hardware;
      serial->silence_timeout = std::max(serial->silence_timeout, 3.0 / o.control_rate);
      serial->reopen_after = std::max(serial->reopen_after, 4 * serial->silence_timeout);
    } else if (o.plant != "sim") {
      throw cli::UsageError("--plant: expected sim or hardware:serial:PATH (got '" + o.plant +
                            "')");
    }
  } catch (const CLI::Error& e) {
    return cli::exit(app, e);
  } catch (const scenario::ScenarioError& e) {
    std::fprintf(stderr, "testbed-robot: %s\n", e.what());
    return 2;
  } catch (const protocol::KeyFileError& e) {
    std::fprintf(stderr, "testbed-robot: --key: %s\n", e.what());
    return 2;
  }

  std::vector<std::string> names;
  if (o.fleet == 0) names.push_back(o.name);
  for (int i = 1; i <= o.fleet; ++i) names.push_back(o.prefix + std::to_string(i));

  std::vector<std::unique_ptr<robot::RobotDaemon>> daemons;
  try {
    for (const std::string& n : names) {
      if (n.size() > protocol::kNameMax)
        throw std::invalid_argument("name '" + n + "' is longer than 32 characters");
      robot::DaemonConfig cfg;
      cfg.name = n;
      cfg.server = server;
      if (o.port > 0)
        cfg.port = static_cast<std::uint16_t>(o.port + static_cast<int>(daemons.size()));
      cfg.defaults = {params, o.control_rate, o.report_rate};
      cfg.verbose = !o.quiet && o.fleet <= 8;
      cfg.key = key;
      if (serial) {
        cfg.plant = protocol::PlantKind::kHardware;
        auto drive = std::make_unique<robot::SerialDrive>(*serial);
        if (cfg.verbose)
          std::fprintf(stderr, "testbed-robot %s: serial drive on %s at %d baud (%s)\n", n.c_str(),
                       serial->path.c_str(), serial->baud,
                       drive->port_open() ? "open" : "not there yet: retrying");
        daemons.push_back(std::make_unique<robot::RobotDaemon>(
            io, cfg, std::unique_ptr<robot::Drive>(std::move(drive))));
      } else {
        auto drive = std::make_unique<robot::SimDrive>(robot::SimSetup{params, {}, std::nullopt});
        daemons.push_back(std::make_unique<robot::RobotDaemon>(io, cfg, std::move(drive)));
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "testbed-robot: %s\n", e.what());
    return 1;
  }
  for (auto& d : daemons) d->start();
  if (!o.quiet)
    std::fprintf(stderr, "testbed-robot: %zu robot%s (%s) -> %s, %s\n", daemons.size(),
                 daemons.size() == 1 ? "" : "s", names.size() == 1 ? names[0].c_str() : (o.prefix + "1..").c_str(),
                 o.server.c_str(), key ? "datagrams signed" : "datagrams unsigned (no --key)");

  asio::signal_set signals(io, SIGINT, SIGTERM);
  signals.async_wait([&](const boost::system::error_code&, int) {
    for (auto& d : daemons) d->stop();
    io.stop();
  });
  io.run();
  for (auto& d : daemons) d->stop();
  return 0;
}
