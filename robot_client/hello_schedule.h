// When a daemon says HELLO, and what it says about being refused. Until it is welcomed it
// says HELLO at every tick of its 100 ms cadence; a server that refuses it (name in use,
// full) makes it back off, doubling from kFirstBackoffNs to kMaxBackoffNs between HELLOs,
// and it keeps trying. It logs the first refusal, then one summary every kSummaryEveryNs
// while refusals go on, and the count when it is welcomed at last. No clock is read here:
// the daemon passes its monotonic time in [ns].
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "protocol/messages.h"

namespace testbed::robot {

class HelloSchedule {
 public:
  static constexpr std::int64_t kFirstBackoffNs = 200'000'000;
  static constexpr std::int64_t kMaxBackoffNs = 5'000'000'000;
  static constexpr std::int64_t kSummaryEveryNs = 30'000'000'000;

  // Whether a HELLO is due now.
  bool due(std::int64_t now_ns) const { return now_ns >= next_ns_; }
  // A HELLO was sent; the next is due `interval_ns` later, or after the back-off if longer.
  void sent(std::int64_t now_ns, std::int64_t interval_ns);
  // A WELCOME refusing it: the back-off doubles. Returns a line to log, or nothing.
  std::optional<std::string> refused(protocol::WelcomeStatus why, std::int64_t now_ns);
  // A WELCOME taking it: no back-off any more. Returns a line to log after refusals.
  std::optional<std::string> welcomed(std::int64_t now_ns);
  std::int64_t backoff_ns() const { return backoff_ns_; }
  std::uint64_t refusals() const { return refusals_; }

 private:
  std::int64_t next_ns_ = 0, backoff_ns_ = 0;
  std::int64_t first_ns_ = 0, told_ns_ = 0;  // the first refusal, the last line about them
  std::uint64_t refusals_ = 0, told_count_ = 0;
};

}  // namespace testbed::robot
