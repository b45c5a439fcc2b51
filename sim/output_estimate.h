// How much a testbed-sim run will write, known before it runs (issue 12.14): the run is
// refused past a limit (--max-output) or past the free space of the file system, rather
// than filling a disk with samples.csv of a 10^7 s scenario.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "scenario/scenario.h"

namespace testbed::sim {

// What the run writes.
struct OutputPlan {
  bool dir = false;    // --out DIR: samples.csv and summary.json
  bool plot = false;   // --plot: DIR/plot.svg
  bool store = false;  // --db FILE: the experiment's rows in the store
};

// Bytes are estimates: samples.csv from rows × a typical row (numbers of 17 significant
// digits, measured within ±10 % on the paper's scenarios), plot.svg and summary.json as
// upper bounds, the store from its measured bytes per sample and per reference row.
struct OutputEstimate {
  std::int64_t log_ticks = 0;       // logged instants, t = 0 .. duration
  std::int64_t rows = 0;            // log_ticks × agents: samples.csv rows, stored samples
  std::uint64_t csv_bytes = 0;      // samples.csv
  std::uint64_t summary_bytes = 0;  // summary.json
  std::uint64_t plot_bytes = 0;     // plot.svg
  std::uint64_t store_bytes = 0;    // growth of the store file

  std::uint64_t dir_bytes() const { return csv_bytes + summary_bytes + plot_bytes; }
  std::uint64_t total() const { return dir_bytes() + store_bytes; }
};

OutputEstimate estimate_outputs(const scenario::Scenario& scenario, const OutputPlan& plan);

// "samples.csv 11 MB (50 404 rows), summary.json 5 kB, plot.svg 300 kB, store 12 MB":
// the parts the plan writes.
std::string describe(const OutputEstimate& estimate, const OutputPlan& plan);

inline constexpr std::uint64_t kDefaultMaxOutput = 2'000'000'000;  // 2 GB

// A size: a number with an optional suffix k/K, M, G, T, P, E (powers of 1000; Ki, Mi,
// Gi, Ti, Pi, Ei: powers of 1024), optionally followed by B: "500M", "10G", "1.5GB",
// "2000000".
// nullopt if it is none, or past 2^64 bytes.
std::optional<std::uint64_t> parse_size(std::string_view text);

// "512 B", "1.5 kB", "105 GB" (SI, 2 or 3 significant digits).
std::string format_size(std::uint64_t bytes);

// The one-line refusal when the estimate is over `limit`, nullopt when within it.
std::optional<std::string> over_limit(const OutputEstimate& estimate, const OutputPlan& plan,
                                      std::uint64_t limit);

// Free space against what goes on each file system.
struct SpaceNeed {
  std::string path;         // the folder (or the store file) the bytes go to
  std::uint64_t bytes = 0;  // estimated
  std::uint64_t fs = 0;     // file system id (statvfs f_fsid): needs on one add up
  std::uint64_t free = 0;   // bytes available to this user (f_bavail × f_frsize)
};
// The one-line refusal for the first file system short of space, nullopt if all fit.
std::optional<std::string> short_of_space(const std::vector<SpaceNeed>& needs);

}  // namespace testbed::sim
