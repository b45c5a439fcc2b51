#include "robot_client/hello_schedule.h"

#include <algorithm>
#include <cstdio>

namespace testbed::robot {

namespace {
std::string reason(protocol::WelcomeStatus why) {
  return why == protocol::WelcomeStatus::kNameInUse
             ? "name in use (another daemon holds it: stop that one, or give this one another --name)"
             : "server full";
}
std::string seconds(std::int64_t ns) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f s", static_cast<double>(ns) / 1e9);
  return b;
}
}  // namespace

void HelloSchedule::sent(std::int64_t now_ns, std::int64_t interval_ns) {
  next_ns_ = now_ns + std::max(interval_ns, backoff_ns_);
}

std::optional<std::string> HelloSchedule::refused(protocol::WelcomeStatus why, std::int64_t now_ns) {
  backoff_ns_ = std::clamp(2 * backoff_ns_, kFirstBackoffNs, kMaxBackoffNs);
  next_ns_ = now_ns + backoff_ns_;
  if (refusals_++ == 0) {
    first_ns_ = told_ns_ = now_ns;
    told_count_ = 1;
    return "refused: " + reason(why) + "; trying again, up to " + seconds(kMaxBackoffNs) + " apart";
  }
  if (now_ns - told_ns_ < kSummaryEveryNs) return std::nullopt;
  const std::uint64_t n = refusals_ - told_count_;
  told_ns_ = now_ns;
  told_count_ = refusals_;
  return "still refused: " + reason(why) + "; " + std::to_string(n) + " refusals in the last " +
         seconds(kSummaryEveryNs) + ", " + std::to_string(refusals_) + " since " +
         seconds(now_ns - first_ns_) + " ago";
}

std::optional<std::string> HelloSchedule::welcomed(std::int64_t now_ns) {
  backoff_ns_ = 0;
  next_ns_ = now_ns;
  if (refusals_ == 0) return std::nullopt;
  const std::string line = "taken after " + std::to_string(refusals_) + " refusals over " +
                           seconds(now_ns - first_ns_);
  refusals_ = told_count_ = 0;
  return line;
}

}  // namespace testbed::robot
