#include "common/cli.h"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace testbed::cli {

void setup(CLI::App& app, std::string footer) {
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.footer(std::move(footer));
}

int exit(const CLI::App& app, const CLI::Error& e) {
  if (dynamic_cast<const CLI::CallForHelp*>(&e)) {
    std::fputs(app.help().c_str(), stdout);
    return 0;
  }
  if (dynamic_cast<const CLI::CallForAllHelp*>(&e)) {
    std::fputs(app.help("", CLI::AppFormatMode::All).c_str(), stdout);
    return 0;
  }
  std::string message = e.what();
  // CLI11 names the program in some messages itself ("testbed-x: The following argument
  // was not expected: ..."): once is enough.
  if (const std::string self = app.get_name() + ": "; message.rfind(self, 0) == 0)
    message.erase(0, self.size());
  std::fprintf(stderr, "%s: error: %s\nRun with --help for more information.\n",
               app.get_name().c_str(), message.c_str());
  return kUsageExit;
}

CLI::Validator check(std::function<std::string(const std::string&)> problem,
                     std::string description) {
  return CLI::Validator(
      [problem = std::move(problem)](std::string& value) { return problem(value); },
      std::move(description));
}

namespace {

template <class T>
bool parses_within(const std::string& v, T lo, T hi) {
  T x{};
  const auto r = std::from_chars(v.data(), v.data() + v.size(), x);
  return r.ec == std::errc() && r.ptr == v.data() + v.size() && x >= lo && x <= hi;
}

}  // namespace

CLI::Validator whole_in(long long lo, long long hi, std::string expected) {
  if (expected.empty())
    expected = "expected a whole number in " + std::to_string(lo) + ".." + std::to_string(hi);
  return check([lo, hi, expected](const std::string& v) {
    return parses_within(v, lo, hi) ? std::string() : expected + " (got '" + v + "')";
  });
}

CLI::Validator number_in(double lo, double hi, std::string expected) {
  return check([lo, hi, expected](const std::string& v) {
    return parses_within(v, lo, hi) && std::isfinite(std::stod(v))
               ? std::string()
               : expected + " (got '" + v + "')";
  });
}

CLI::Option* repeatable(CLI::Option* option) {
  return option->expected(1)->allow_extra_args(false)->multi_option_policy(
      CLI::MultiOptionPolicy::TakeAll);
}

}  // namespace testbed::cli
