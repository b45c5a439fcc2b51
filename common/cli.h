// The command-line front ends' one way of parsing arguments: CLI11, set up the same way
// in every main, with the same usage errors. `--help` prints the usage on stdout and
// exits 0; bad usage prints
//   testbed-X: error: MESSAGE
//   Run with --help for more information.
// on stderr and exits 2.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace testbed::cli {

inline constexpr int kUsageExit = 2;  // the exit code of bad usage, in every front end

// Bad usage a front end finds itself (a value out of its range, options that do not go
// together); what() is the message. Thrown from a check, a callback or after parse().
struct UsageError : CLI::ParseError {
  explicit UsageError(std::string message)
      : CLI::ParseError("UsageError", std::move(message), kUsageExit) {}
};

// Sets up `app` as every front end has it: a repeated option's last value wins (as the
// hand-written loops had it; options collected into a list say so themselves), and
// `footer` (exit codes, signals, details) after the list of options.
void setup(CLI::App& app, std::string footer);

// The exit after a CLI11 error from parse() or a UsageError: --help prints the usage on
// stdout and returns 0; any other error prints the two lines above and returns 2.
int exit(const CLI::App& app, const CLI::Error& e);

// A CLI11 check from `problem(value)`: "" when the value is good, else the message
// (CLI11 puts the option's name in front: "--ws-rate: expected ...").
CLI::Validator check(std::function<std::string(const std::string&)> problem,
                     std::string description = "");

// A check that the value is, whole, an integer in lo..hi; the message is `expected` (by
// default "expected a whole number in LO..HI") and " (got 'VALUE')".
CLI::Validator whole_in(long long lo, long long hi, std::string expected = "");

// A check that the value is, whole, a finite number in [lo, hi] (from_chars: no spaces,
// no hex); the message is `expected` (e.g. "expected a rate in [1, 100] Hz") and
// " (got 'VALUE')".
CLI::Validator number_in(double lo, double hi, std::string expected);

// Makes `option` repeatable the way every front end's list options are: one value after
// each `--opt`, every occurrence kept in order. Returns `option`.
CLI::Option* repeatable(CLI::Option* option);

}  // namespace testbed::cli
