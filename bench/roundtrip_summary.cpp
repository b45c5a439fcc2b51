// Aggregates one GET /api/robots snapshot over a fleet, for bench/roundtrip.sh (issue 3).
// Reads the HTTP response (or its JSON body) on stdin and prints `key=value` lines, so
// the script needs neither python3 nor jq: only what the build already installs.
//   bench-roundtrip-summary --prefix P [--period-us T [--floor-us F]] < response
// Per robot the server gives input_roundtrip_us {p50, p99, count}; over the robots named
// P<digits> this prints the median, min and max of the p50s, the median and max of the
// p99s, the total count, and the link and loop counters beside them.
//
// With --period-us T (the control period), each robot's p50 is also split into whole
// periods of schedule (the wait for the control tick that uses the input and for the
// report that carries it) and the rest: timer lateness, the tick's computation and the
// network. The split rounds to the nearest period, so it holds while the rest is < T/2.
// With --floor-us F (the ping-pong floor's p50) the rest is also given in floors.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/cli.h"

namespace {

using nlohmann::json;

// The lower median: always one robot's value, never the mean of two robots that sit in
// different modes (a 10 ms average of 0.1 ms and 20 ms describes no robot).
double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<long>((v.size() - 1) / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}
double max_of(const std::vector<double>& v) { return v.empty() ? 0 : *std::max_element(v.begin(), v.end()); }
double min_of(const std::vector<double>& v) { return v.empty() ? 0 : *std::min_element(v.begin(), v.end()); }

bool named(const std::string& name, const std::string& prefix) {
  if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) return false;
  return std::all_of(name.begin() + static_cast<long>(prefix.size()), name.end(),
                     [](char c) { return c >= '0' && c <= '9'; });
}

// The JSON body: after the blank line that ends the headers, if there are headers.
std::string body_of(const std::string& text) {
  if (text.rfind("HTTP/", 0) != 0) return text;
  const auto end = text.find("\r\n\r\n");
  return end == std::string::npos ? std::string() : text.substr(end + 4);
}

void print(const char* key, double v) { std::printf("%s=%.10g\n", key, v); }

}  // namespace

int main(int argc, char** argv) {
  std::string prefix;
  double period_us = 0, floor_us = 0;
  CLI::App app{
      "bench-roundtrip-summary: the round trips of the robots named P..., from a GET "
      "/api/robots response on stdin.",
      "bench-roundtrip-summary"};
  testbed::cli::setup(app,
                      "Exit codes: 0 ok, 1 a response that is not the robots' array, 2 bad usage.");
  app.add_option("--prefix", prefix, "the robots' name prefix (required)")
      ->type_name("P")
      ->required();
  const auto positive =
      testbed::cli::number_in(std::nextafter(0.0, 1.0), HUGE_VAL, "expected microseconds > 0");
  app.add_option("--period-us", period_us, "the control period [µs]")
      ->type_name("T")
      ->check(positive);
  app.add_option("--floor-us", floor_us, "the network floor [µs] (with --period-us)")
      ->type_name("F")
      ->check(positive);
  try {
    app.parse(argc, argv);
    if (prefix.empty()) throw testbed::cli::UsageError("--prefix: must not be empty");
  } catch (const CLI::Error& e) {
    return testbed::cli::exit(app, e);
  }
  const std::string text{std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>()};
  json robots;
  try {
    robots = json::parse(body_of(text));
    if (!robots.is_array()) throw std::runtime_error("expected a JSON array of robots");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench-roundtrip-summary: GET /api/robots: %s\n", e.what());
    return 1;
  }
  std::vector<double> p50, p99, rtt_us, input_age_ms;
  std::map<long, std::vector<double>> periods;  // robots' p50s by whole control periods in them
  double n = 0, connected = 0, running = 0, samples = 0, states = 0, datagrams = 0, gaps = 0;
  double late = 0, overruns = 0, ticks = 0, exec_max_us = 0, loss_max = 0;
  try {
    for (const json& r : robots) {
      if (!named(r.at("name").get<std::string>(), prefix)) continue;
      ++n;
      connected += r.at("link") == "connected";
      const json& lat = r.at("input_roundtrip_us");
      if (lat.at("count").get<double>() > 0) {
        p50.push_back(lat.at("p50").get<double>());
        p99.push_back(lat.at("p99").get<double>());
        if (period_us > 0) periods[std::lround(p50.back() / period_us)].push_back(p50.back());
      }
      samples += lat.at("count").get<double>();
      states += r.at("states").get<double>();
      datagrams += r.at("datagrams").get<double>();
      gaps += r.at("sequence_gaps").get<double>();
      late += r.at("late_datagrams").get<double>();
      loss_max = std::max(loss_max, r.at("loss_percent").get<double>());
      rtt_us.push_back(r.at("rtt_ms").get<double>() * 1e3);
      const json& s = r.at("state");
      if (s.is_null()) continue;
      running += s.at("mode") == "running";
      overruns += s.at("overruns").get<double>();
      ticks += s.at("ticks").get<double>();
      exec_max_us = std::max(exec_max_us, s.at("exec_time_max_us").get<double>());
      input_age_ms.push_back(s.at("input_age").get<double>() * 1e3);
    }
  } catch (const json::exception& e) {
    std::fprintf(stderr, "bench-roundtrip-summary: GET /api/robots: unexpected robot entry: %s\n", e.what());
    return 1;
  }
  print("robots", n);
  print("connected", connected);
  print("running", running);
  print("p50_median_us", median(p50));
  print("p50_min_us", min_of(p50));
  print("p50_max_us", max_of(p50));
  print("p99_median_us", median(p99));
  print("p99_max_us", max_of(p99));
  // Per group: how many robots, the median p50 and what is left of it after k periods.
  std::string sched;
  for (const auto& [k, v] : periods) {
    char buf[160];
    const double m = median(v), rest = m - static_cast<double>(k) * period_us;
    int n = std::snprintf(buf, sizeof buf, "%s%ldT ×%zu: p50 %.0f, rest %.0f", sched.empty() ? "" : "; ",
                          k, v.size(), m, rest);
    if (floor_us > 0 && n > 0)
      std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n), " (%.1f × floor)", rest / floor_us);
    sched += buf;
  }
  std::printf("schedule=%s\n", sched.c_str());
  print("samples", samples);
  print("states", states);
  print("datagrams", datagrams);
  print("sequence_gaps", gaps);
  print("late_datagrams", late);
  print("loss_percent_max", loss_max);
  print("overruns", overruns);
  print("ticks", ticks);
  print("exec_time_max_us", exec_max_us);
  print("rtt_median_us", median(rtt_us));
  print("input_age_median_ms", median(input_age_ms));
  return 0;
}
