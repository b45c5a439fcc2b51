// The monotonic clock every send_time_ns and arrival time is read from.
#pragma once

#include <cstdint>
#include <ctime>

namespace testbed::protocol {

inline std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace testbed::protocol
