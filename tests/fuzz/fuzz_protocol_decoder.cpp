// libFuzzer target: protocol::decode over arbitrary bytes (every message type). A finding
// is a crash, a sanitizer report, or a broken guarantee of docs/protocol.md (the checks of
// protocol_checks.h: a decoded datagram re-encodes to the same bytes, among others).
// Run by `./testbed fuzz`; a crash it saves becomes a file of tests/fuzz/regressions/protocol/.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "tests/fuzz/protocol_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string broken = testbed::fuzz::check_datagram({data, size});
  if (!broken.empty()) {
    std::fprintf(stderr, "fuzz_protocol_decoder: %s\n", broken.c_str());
    std::abort();
  }
  return 0;
}
