#include "sim/output_estimate.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>

#include "sim/simulator.h"

namespace testbed::sim {
namespace {

// samples.csv: t and 11 numbers with 17 significant digits ("-0.12345678901234568" is 20
// characters, "0.5" 3, "1.2345678901234567e-05" 22); the paper's scenarios average
// 18.9 to 19.7 characters a number (measured), rows of non-finite numbers far fewer.
constexpr double kCsvNumberBytes = 19.5;
constexpr int kCsvNumbers = 12;
constexpr int kCsvSeparators = 13;  // 12 commas and the newline
constexpr std::uint64_t kCsvHeaderBytes = 54;

// plot.svg, upper bounds: write_svg_plot draws at most 2 001 points a line, each at most
// "1234.56,1234.56 "; two lines per agent (path, |e|) and the reference; four snapshots.
constexpr std::uint64_t kSvgFixedBytes = 12'000;
constexpr std::uint64_t kSvgLineBytes = 2001 * 16 + 200;
constexpr std::uint64_t kSvgSnapshotBytesPerAgent = 4 * 400;

// summary.json: its fixed part and, per agent, every field with 17 digits and odometry.
constexpr std::uint64_t kSummaryFixedBytes = 512;
constexpr std::uint64_t kSummaryAgentBytes = 1024;

// The store, measured with testbed-sim --db on the paper's scenarios (circle_pentagon,
// lemniscate_wedge, experiment_lemniscate: within 1 %): a sample row with its index
// entries, besides its agent id (stored twice, row and index); a reference row per log
// tick; the file with its schema and nothing in it.
constexpr double kStoreSampleBytes = 186;
constexpr double kStoreReferenceBytes = 101;
constexpr std::uint64_t kStoreFixedBytes = 48 * 1024;

// 50404 as "50 404" (rows are never negative).
std::string with_thousands(std::int64_t v) {
  const std::string digits = std::to_string(v);
  std::string s;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) s += ' ';
    s += digits[i];
  }
  return s;
}

// The least whole number of the largest unit that holds `bytes`, as --max-output takes it:
// 105.3 GB is "106G".
std::string size_argument(std::uint64_t bytes) {
  static constexpr const char* kSuffix[] = {"", "K", "M", "G", "T", "P", "E"};
  double v = static_cast<double>(bytes);
  std::size_t u = 0;
  while (v >= 1000 && u + 1 < std::size(kSuffix)) v /= 1000, ++u;
  return std::to_string(static_cast<std::uint64_t>(std::ceil(v))) + kSuffix[u];
}

std::uint64_t to_bytes(double v) {
  constexpr double kMax = 1.8e19;  // just under 2^64
  return v >= kMax ? std::numeric_limits<std::uint64_t>::max() : static_cast<std::uint64_t>(v);
}

}  // namespace

OutputEstimate estimate_outputs(const scenario::Scenario& sc, const OutputPlan& plan) {
  OutputEstimate e;
  const auto agents = static_cast<std::int64_t>(sc.agents.size());
  e.log_ticks = log_tick_count(sc);
  e.rows = e.log_ticks * agents;
  double id_bytes = 0;  // over one log tick, every agent
  for (const scenario::AgentSpec& a : sc.agents) id_bytes += static_cast<double>(a.id.size());
  const double ticks = static_cast<double>(e.log_ticks);
  if (plan.dir) {
    const double per_tick =
        static_cast<double>(agents) * (kCsvNumbers * kCsvNumberBytes + kCsvSeparators) + id_bytes;
    e.csv_bytes = kCsvHeaderBytes + to_bytes(ticks * per_tick);
    e.summary_bytes = kSummaryFixedBytes + kSummaryAgentBytes * static_cast<std::uint64_t>(agents);
  }
  if (plan.dir && plan.plot) {
    const auto n = static_cast<std::uint64_t>(agents);
    e.plot_bytes = kSvgFixedBytes + (2 * n + 1) * kSvgLineBytes + n * kSvgSnapshotBytesPerAgent;
  }
  if (plan.store) {
    const double per_tick =
        static_cast<double>(agents) * kStoreSampleBytes + 2 * id_bytes + kStoreReferenceBytes;
    e.store_bytes = kStoreFixedBytes + to_bytes(ticks * per_tick);
  }
  return e;
}

std::string describe(const OutputEstimate& e, const OutputPlan& plan) {
  std::string s;
  auto part = [&s](const std::string& p) { s += (s.empty() ? "" : ", ") + p; };
  if (plan.dir)
    part("samples.csv " + format_size(e.csv_bytes) + " (" + with_thousands(e.rows) + " rows)");
  if (plan.dir) part("summary.json " + format_size(e.summary_bytes));
  if (plan.dir && plan.plot) part("plot.svg " + format_size(e.plot_bytes));
  if (plan.store)
    part("store " + format_size(e.store_bytes) + " (" + with_thousands(e.rows) + " samples)");
  return s;
}

std::optional<std::uint64_t> parse_size(std::string_view text) {
  double v = 0;
  const char* end = text.data() + text.size();
  const auto r = std::from_chars(text.data(), end, v, std::chars_format::fixed);
  if (r.ec != std::errc() || r.ptr == text.data() || !(v >= 0) || !std::isfinite(v))
    return std::nullopt;
  std::string_view rest(r.ptr, static_cast<std::size_t>(end - r.ptr));
  double mult = 1;
  if (!rest.empty() && rest != "B" && rest != "b") {
    static constexpr std::string_view kPrefixes = "KMGTPE";
    const char c = rest[0] == 'k' ? 'K' : rest[0];
    const std::size_t k = kPrefixes.find(c);
    if (k == std::string_view::npos) return std::nullopt;
    rest.remove_prefix(1);
    const bool binary = !rest.empty() && rest[0] == 'i';
    if (binary) rest.remove_prefix(1);
    if (!rest.empty() && rest != "B" && rest != "b") return std::nullopt;
    mult = std::pow(binary ? 1024.0 : 1000.0, static_cast<double>(k + 1));
  }
  const double bytes = std::round(v * mult);
  if (bytes >= 18446744073709551616.0) return std::nullopt;  // 2^64
  return static_cast<std::uint64_t>(bytes);
}

std::string format_size(std::uint64_t bytes) {
  static constexpr const char* kUnits[] = {"B", "kB", "MB", "GB", "TB", "PB", "EB"};
  double v = static_cast<double>(bytes);
  std::size_t u = 0;
  while (v >= 999.5 && u + 1 < std::size(kUnits)) v /= 1000, ++u;
  char buf[32];
  if (u == 0)
    std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(bytes));
  else
    std::snprintf(buf, sizeof buf, v < 9.95 ? "%.1f %s" : "%.0f %s", v, kUnits[u]);
  return buf;
}

std::optional<std::string> over_limit(const OutputEstimate& e, const OutputPlan& plan,
                                      std::uint64_t limit) {
  if (e.total() <= limit) return std::nullopt;
  return "the outputs would take about " + format_size(e.total()) + " (" + describe(e, plan) +
         "), over the " + format_size(limit) +
         " limit: shorten duration, lower log_rate, or allow it with --max-output SIZE (e.g. "
         "--max-output " +
         size_argument(e.total()) + "); nothing written";
}

std::optional<std::string> short_of_space(const std::vector<SpaceNeed>& needs) {
  std::map<std::uint64_t, std::uint64_t> on_fs;  // bytes needed per file system
  for (const SpaceNeed& n : needs) on_fs[n.fs] += n.bytes;
  for (const SpaceNeed& n : needs) {
    const std::uint64_t need = on_fs[n.fs];
    if (need > n.free)
      return n.path + ": " + format_size(n.free) +
             " free on its file system, the outputs need about " + format_size(need) +
             "; nothing written";
  }
  return std::nullopt;
}

}  // namespace testbed::sim
