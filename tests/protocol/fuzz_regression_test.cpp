// Replays fuzz_protocol_decoder's inputs under the normal build: every seed of
// tests/fuzz/corpus/protocol/ and every saved finding of tests/fuzz/regressions/protocol/
// goes through the same checks as the fuzzer (tests/fuzz/protocol_checks.h). A crash the
// fuzzer finds becomes a test by adding its input file to regressions/ (see
// docs/reliability.md, "Fuzzing").
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "protocol/messages.h"
#include "tests/fuzz/corpus_files.h"
#include "tests/fuzz/protocol_checks.h"

namespace testbed::protocol {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> files_in(const std::string& folder) {
  return fuzz::files_in(folder, TESTBED_SOURCE_DIR);
}

std::vector<std::uint8_t> bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(FuzzRegression, EveryProtocolFindingIsHandled) {
  for (const fs::path& p : files_in("tests/fuzz/regressions/protocol"))
    EXPECT_EQ(fuzz::check_datagram(bytes_of(p)), "") << p;
}

// The seeds: every message type decodes (so the fuzzer starts from each layout), and the
// broken ones (named 2N_...) are rejected; any other change means the wire format moved
// and the seeds need regenerating (tests/fuzz/make_protocol_corpus.cpp).
TEST(FuzzRegression, ProtocolSeedsDecodeAsTheirNamesSay) {
  const auto files = files_in("tests/fuzz/corpus/protocol");
  std::vector<bool> seen(14, false);
  for (const fs::path& p : files) {
    const auto data = bytes_of(p);
    EXPECT_EQ(fuzz::check_datagram(data), "") << p;
    const Decoded d = decode(data);
    const int number = std::stoi(p.filename().string().substr(0, 2));
    if (number >= 20) {
      EXPECT_FALSE(d.ok()) << p;
      continue;
    }
    ASSERT_TRUE(d.ok()) << p << ": " << to_string(d.error);
    EXPECT_EQ(static_cast<int>(d.header.type), number) << p;
    seen[static_cast<std::size_t>(number)] = true;
  }
  for (int t = 1; t <= 13; ++t)
    EXPECT_TRUE(seen[static_cast<std::size_t>(t)]) << "no seed of type " << t;
}

}  // namespace
}  // namespace testbed::protocol
