// The include checker itself, on temporary trees: a forbidden include is reported, an
// allowed one is not, and so is a folder without a rule.
#include "tests/architecture/include_rules.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace testbed::architecture {
namespace {

namespace fs = std::filesystem;

const char* const kDoc = R"(# Layers

```include-rules
group asio = boost/asio/ boost/system/
group eigen = Eigen/
control: control | eigen   # pure math
sim: control sim | eigen
server: control sim server | asio eigen
tests: *
```
)";

class Tree : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("include_rules_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    write("control/plant.h", "#pragma once\n#include <Eigen/Core>\n#include <vector>\n");
    write("control/plant.cpp", "#include \"control/plant.h\"\n");
    write("sim/simulator.cpp", "#include \"control/plant.h\"\n#include \"sim/simulator.h\"\n");
    write("server/hub.cpp", "#include <boost/asio/io_context.hpp>\n#include \"sim/simulator.h\"\n");
    write("tests/anything_test.cpp", "#include \"server/hub.h\"\n#include <boost/asio.hpp>\n");
  }
  void TearDown() override { fs::remove_all(root_); }
  void write(const std::string& rel, const std::string& text) {
    fs::create_directories((root_ / rel).parent_path());
    std::ofstream(root_ / rel) << text;
  }
  std::vector<std::string> check() const { return check_tree(root_, parse_rules(kDoc)); }

  fs::path root_;
};

TEST_F(Tree, AllowedIncludesPass) { EXPECT_EQ(check(), std::vector<std::string>{}); }

TEST_F(Tree, ControlIncludingSimIsReported) {
  write("control/controller.cpp",
        "#include \"control/plant.h\"\n  #  include \"sim/simulator.h\"\n");
  EXPECT_EQ(check(), std::vector<std::string>{
                         "control/controller.cpp:2: \"sim/simulator.h\": sim/ is not allowed"});
}

TEST_F(Tree, ControlIncludingAsioIsReported) {
  write("control/io.h", "#pragma once\n#include <boost/system/error_code.hpp>\n");
  EXPECT_EQ(check(), std::vector<std::string>{
                         "control/io.h:2: <boost/system/error_code.hpp>: asio is not allowed"});
}

TEST_F(Tree, SimIncludingServerIsReported) {
  write("sim/deep/nested.h", "#include \"server/hub.h\"\n");
  EXPECT_EQ(check(), std::vector<std::string>{
                         "sim/deep/nested.h:1: \"server/hub.h\": server/ is not allowed"});
}

TEST_F(Tree, AFolderWithoutARuleIsReported) {
  write("newlib/thing.cpp", "#include \"control/plant.h\"\n");
  EXPECT_EQ(check(), std::vector<std::string>{"newlib/: no rule in docs/architecture.md"});
}

TEST_F(Tree, IncludesOfNonFoldersAndOtherHeadersAreFree) {
  // "plant.h" (no folder), "build/x.h" (not a folder of the tree), <cmath> (no group).
  write("control/free.cpp", "#include \"plant.h\"\n#include \"nosuch/x.h\"\n#include <cmath>\n");
  EXPECT_EQ(check(), std::vector<std::string>{});
}

TEST(IncludeRules, ParsesGroupsAndFolders) {
  const IncludeRules r = parse_rules(kDoc);
  EXPECT_EQ(r.groups.at("asio"), (std::vector<std::string>{"boost/asio/", "boost/system/"}));
  EXPECT_EQ(r.folders.at("server").folders, (std::set<std::string>{"control", "server", "sim"}));
  EXPECT_EQ(r.folders.at("server").groups, (std::set<std::string>{"asio", "eigen"}));
  EXPECT_TRUE(r.folders.at("tests").any);
}

TEST(IncludeRules, BadRulesAreRefused) {
  EXPECT_THROW(parse_rules("no block here"), std::invalid_argument);
  EXPECT_THROW(parse_rules("```include-rules\ncontrol control\n```\n"), std::invalid_argument);
  EXPECT_THROW(parse_rules("```include-rules\ncontrol: control | nosuch\n```\n"),
               std::invalid_argument);
}

}  // namespace
}  // namespace testbed::architecture
