// Internal invariants: one assertion macro, always on (also in release builds).
// Bad user input never reaches this: it is rejected with a message where it enters.
#pragma once

namespace testbed {
[[noreturn]] void check_failed(const char* expr, const char* file, int line, const char* msg);
}  // namespace testbed

#define TESTBED_CHECK(cond, msg)                                          \
  do {                                                                    \
    if (!(cond)) ::testbed::check_failed(#cond, __FILE__, __LINE__, msg); \
  } while (false)
