// The tree against the allow-list of docs/architecture.md: every folder's #includes are
// ones its layer may use (a failure names the file, the line and the include).
#include <gtest/gtest.h>

#include <string>

#include "tests/architecture/include_rules.h"

namespace testbed::architecture {
namespace {

TEST(TreeIncludes, EveryFolderIncludesOnlyWhatItsLayerMayUse) {
  const IncludeRules rules =
      parse_rules(read_file(std::string(TESTBED_SOURCE_DIR) + "/docs/architecture.md"));
  EXPECT_TRUE(rules.folders.count("control"));  // the document has the rules
  std::string report;
  for (const std::string& v : check_tree(TESTBED_SOURCE_DIR, rules)) report += v + "\n";
  EXPECT_EQ(report, "") << "edit the include or docs/architecture.md's include-rules";
}

}  // namespace
}  // namespace testbed::architecture
