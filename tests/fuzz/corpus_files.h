// The files of a fuzzer's corpus or regression folder, for the tests that replay them
// under the normal build (tests/{protocol,sim}/fuzz_regression_test.cpp).
#pragma once

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

namespace testbed::fuzz {

// The regular files of `folder` (relative to the source tree), sorted, without hidden
// ones (.gitkeep keeps an empty folder in git).
inline std::vector<std::filesystem::path> files_in(const std::string& folder, const std::string& root) {
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(root + "/" + folder))
    if (e.is_regular_file() && e.path().filename().string().front() != '.')
      files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace testbed::fuzz
