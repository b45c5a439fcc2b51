#include "common/check.h"

#include <cstdio>
#include <cstdlib>

namespace testbed {
void check_failed(const char* expr, const char* file, int line, const char* msg) {
  std::fprintf(stderr, "internal error: %s:%d: check failed: %s (%s)\n", file, line, expr, msg);
  std::abort();
}
}  // namespace testbed
