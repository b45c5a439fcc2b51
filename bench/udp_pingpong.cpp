// The network floor of the reference-to-state round trip (issue 3): a bare UDP
// ping-pong between two threads on 127.0.0.1, datagrams the size of a REFERENCE.
// No protocol, no control loop: what the kernel's loopback path and two thread
// wake-ups cost. Run (bench/roundtrip.sh runs it in the same command as the fleets):
//   build/bin/bench-udp-pingpong [--round-trips 20000] [--warmup 1000] [--size 148] [--busy-poll]
// Prints one JSON line; times in µs.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <numeric>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "common/cli.h"

namespace {

constexpr std::size_t kReferenceDatagram = 148;  // 24-byte header + 124-byte body (docs/protocol.md)

struct Options {
  int round_trips = 20000;
  int warmup = 1000;
  int size = static_cast<int>(kReferenceDatagram);
  bool busy_poll = false;  // spin on non-blocking recv instead of sleeping in it
};

void add_options(CLI::App& app, Options& o) {
  testbed::cli::setup(
      app, "Exit codes: 0 ok, 1 no round trip completed or a socket failed, 2 bad usage.");
  app.add_option("--round-trips", o.round_trips, "round trips measured")
      ->type_name("N")
      ->check(testbed::cli::whole_in(1, 10'000'000))
      ->capture_default_str();
  app.add_option("--warmup", o.warmup, "round trips before measuring")
      ->type_name("N")
      ->check(testbed::cli::whole_in(0, 10'000'000))
      ->capture_default_str();
  app.add_option("--size", o.size, "datagram size [bytes]")
      ->type_name("BYTES")
      ->check(testbed::cli::whole_in(1, 1200))
      ->capture_default_str();
  app.add_flag("--busy-poll", o.busy_poll, "spin on non-blocking recv instead of sleeping in it");
}

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// A UDP socket on 127.0.0.1 with an ephemeral port. Receives time out after 1 s, so a
// lost datagram costs one timeout, never a hang.
class LoopbackSocket {
 public:
  LoopbackSocket() : fd_(::socket(AF_INET, SOCK_DGRAM, 0)) {
    if (fd_ < 0) fail("socket");
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) < 0) fail("bind 127.0.0.1");
    socklen_t n = sizeof addr_;
    if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr_), &n) < 0) fail("getsockname");
    const timeval tv{1, 0};
    if (::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv) < 0) fail("SO_RCVTIMEO");
  }
  ~LoopbackSocket() { ::close(fd_); }
  LoopbackSocket(const LoopbackSocket&) = delete;
  LoopbackSocket& operator=(const LoopbackSocket&) = delete;

  void connect_to(const LoopbackSocket& peer) {
    if (::connect(fd_, reinterpret_cast<const sockaddr*>(&peer.addr_), sizeof peer.addr_) < 0)
      fail("connect");
  }
  bool send(const std::vector<std::uint8_t>& d) const { return ::send(fd_, d.data(), d.size(), 0) > 0; }
  // Blocking receive (busy = false) or a spin on non-blocking receives; false after 1 s
  // without a datagram, or when `stop` is set.
  bool recv(std::vector<std::uint8_t>& d, bool busy, const std::atomic<bool>& stop) const {
    if (!busy) {
      while (!stop.load(std::memory_order_relaxed)) {
        if (::recv(fd_, d.data(), d.size(), 0) > 0) return true;
        if (errno != EINTR) return false;
      }
      return false;
    }
    const std::int64_t give_up = monotonic_ns() + 1'000'000'000;
    while (!stop.load(std::memory_order_relaxed) && monotonic_ns() < give_up)
      if (::recv(fd_, d.data(), d.size(), MSG_DONTWAIT) > 0) return true;
    return false;
  }

 private:
  [[noreturn]] static void fail(const char* what) {
    throw std::runtime_error(std::string(what) + ": " + std::strerror(errno));
  }
  int fd_;
  sockaddr_in addr_{};
};

struct Result {
  std::vector<double> us;  // one round trip per entry [µs]
  int lost = 0;            // round trips that timed out (resent)
};

// The client thread sends, waits for the echo, and times it; the echo thread returns
// every datagram as it comes.
Result run(const Options& o) {
  LoopbackSocket client, echo;
  client.connect_to(echo);
  echo.connect_to(client);
  std::atomic<bool> stop{false};
  std::thread echoer([&] {
    std::vector<std::uint8_t> buf(static_cast<std::size_t>(o.size));
    while (!stop.load(std::memory_order_relaxed))
      if (echo.recv(buf, o.busy_poll, stop)) echo.send(buf);
  });
  Result r;
  r.us.reserve(static_cast<std::size_t>(o.round_trips));
  std::vector<std::uint8_t> out(static_cast<std::size_t>(o.size), 0x5a), in(out.size());
  const std::atomic<bool> never{false};
  for (int i = 0; i < o.warmup + o.round_trips; ++i) {
    const std::int64_t t0 = monotonic_ns();
    if (!client.send(out) || !client.recv(in, o.busy_poll, never)) {
      ++r.lost;
      if (r.lost > 10) break;  // the loopback is not working: report what we have
      continue;
    }
    const std::int64_t t1 = monotonic_ns();
    if (i >= o.warmup) r.us.push_back(static_cast<double>(t1 - t0) / 1e3);
  }
  stop = true;
  echoer.join();
  return r;
}

// The same nearest-rank percentile the server uses for input_roundtrip_us.
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::size_t>(std::min<double>(static_cast<double>(v.size() - 1),
                                                           p / 100.0 * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "bench-udp-pingpong: the network floor of the reference-to-state round trip, a "
      "bare UDP ping-pong between two threads on 127.0.0.1. Prints one JSON line; "
      "times in µs.",
      "bench-udp-pingpong"};
  add_options(app, o);
  try {
    app.parse(argc, argv);
  } catch (const CLI::Error& e) {
    return testbed::cli::exit(app, e);
  }
  Result r;
  try {
    r = run(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench-udp-pingpong: %s\n", e.what());
    return 1;
  }
  if (r.us.empty()) {
    std::fprintf(stderr, "bench-udp-pingpong: no round trip completed (%d lost)\n", r.lost);
    return 1;
  }
  const double mean = std::accumulate(r.us.begin(), r.us.end(), 0.0) / static_cast<double>(r.us.size());
  std::printf(
      "{\"bench\":\"udp_pingpong\",\"mode\":\"%s\",\"size\":%d,\"round_trips\":%zu,\"warmup\":%d,"
      "\"p50_us\":%.2f,\"p99_us\":%.2f,\"mean_us\":%.2f,\"min_us\":%.2f,\"max_us\":%.2f,\"lost\":%d}\n",
      o.busy_poll ? "busy-poll" : "blocking", o.size, r.us.size(), o.warmup, percentile(r.us, 50),
      percentile(r.us, 99), mean, *std::min_element(r.us.begin(), r.us.end()),
      *std::max_element(r.us.begin(), r.us.end()), r.lost);
  return r.lost > 10 ? 1 : 0;
}
