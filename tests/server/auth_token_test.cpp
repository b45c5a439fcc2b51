// Tests server/auth_token.*: the token file made at first start, reused, and refused
// when others can read it, it is too short, or a given file is missing.
#include "server/auth_token.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace testbed::server {
namespace {

namespace fs = std::filesystem;

class TokenFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("auth_token_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text, fs::perms mode) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    fs::permissions(p, mode);
    return p;
  }
  static std::string slurp(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  // The message of the TokenError `f` throws ("" if it throws none).
  template <class F>
  static std::string refusal(F f) {
    try {
      f();
    } catch (const TokenError& e) {
      return e.what();
    }
    return "";
  }

  fs::path dir_;
};

TEST_F(TokenFileTest, CreatesAnOwnerOnlyFileWith64HexDigits) {
  const fs::path p = dir_ / "testbed.token";
  const TokenFile tf = load_or_create_token(p);
  EXPECT_TRUE(tf.created);
  EXPECT_EQ(tf.path, p);
  ASSERT_EQ(tf.token.size(), 64u);
  EXPECT_EQ(tf.token.find_first_not_of("0123456789abcdef"), std::string::npos) << tf.token;
  EXPECT_EQ(slurp(p), tf.token + "\n");
  struct stat st {};
  ASSERT_EQ(::stat(p.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_TRUE(S_ISREG(st.st_mode));
}

TEST_F(TokenFileTest, ReusesTheFileOnTheNextStart) {
  const fs::path p = dir_ / "testbed.token";
  const TokenFile first = load_or_create_token(p);
  const TokenFile second = load_or_create_token(p);
  EXPECT_FALSE(second.created);
  EXPECT_EQ(second.token, first.token);
  EXPECT_NE(load_or_create_token(dir_ / "other.token").token, first.token);  // random each time
}

TEST_F(TokenFileTest, TakesAGivenTokenOnItsFirstLine) {
  const std::string token(40, 'k');
  const fs::path p = write("given.token", token + "\nanything after\n", fs::perms::owner_read);
  EXPECT_EQ(load_token(p).token, token);
  EXPECT_EQ(load_or_create_token(p).token, token);
}

TEST_F(TokenFileTest, RefusesAFileOthersMayReadNamingItAndTheFix) {
  const fs::path p = write("open.token", std::string(64, 'a') + "\n",
                           fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read |
                               fs::perms::others_read);
  for (const std::string& message : {refusal([&] { load_token(p); }), refusal([&] { load_or_create_token(p); })}) {
    EXPECT_NE(message.find(p.string()), std::string::npos) << message;
    EXPECT_NE(message.find("mode 644"), std::string::npos) << message;
    EXPECT_NE(message.find("chmod 600"), std::string::npos) << message;
  }
  EXPECT_EQ(slurp(p), std::string(64, 'a') + "\n");  // left as it was
}

TEST_F(TokenFileTest, RefusesAShortOrEmptyToken) {
  const fs::path shorter = write("short.token", std::string(31, 'a') + "\n", fs::perms::owner_read);
  const std::string message = refusal([&] { load_token(shorter); });
  EXPECT_NE(message.find("31 characters"), std::string::npos) << message;
  EXPECT_NE(message.find("at least 32"), std::string::npos) << message;
  EXPECT_NE(message.find(shorter.string()), std::string::npos) << message;
  const fs::path empty = write("empty.token", "", fs::perms::owner_read | fs::perms::owner_write);
  EXPECT_NE(refusal([&] { load_or_create_token(empty); }).find("0 characters"), std::string::npos);
  const fs::path spaced = write("spaced.token", std::string(20, 'a') + " " + std::string(20, 'b'),
                                fs::perms::owner_read);
  EXPECT_NE(refusal([&] { load_token(spaced); }).find("without spaces"), std::string::npos);
}

TEST_F(TokenFileTest, AGivenFileMustExistAndIsNotCreated) {
  const fs::path p = dir_ / "missing.token";
  const std::string message = refusal([&] { load_token(p); });
  EXPECT_NE(message.find(p.string()), std::string::npos) << message;
  EXPECT_NE(message.find("does not exist"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(p));
}

TEST_F(TokenFileTest, RefusesADirectoryAndAFolderThatIsNotThere) {
  fs::create_directories(dir_ / "d");
  fs::permissions(dir_ / "d", fs::perms::owner_all);
  EXPECT_NE(refusal([&] { load_token(dir_ / "d"); }).find("not a regular file"), std::string::npos);
  EXPECT_NE(refusal([&] { load_or_create_token(dir_ / "nowhere" / "testbed.token"); }).find("cannot create"),
            std::string::npos);
}

TEST(TokenPathTest, BesideTheDatabaseOrInTheWorkingDirectory) {
  EXPECT_EQ(default_token_path("/var/lab/testbed.db"), fs::path("/var/lab/testbed.token"));
  EXPECT_EQ(default_token_path("data/x.db"), fs::path("data/testbed.token"));
  EXPECT_EQ(default_token_path("testbed.db"), fs::path("testbed.token"));
  EXPECT_EQ(default_token_path(":memory:"), fs::path("testbed.token"));
  EXPECT_EQ(default_token_path("file:x?mode=memory"), fs::path("testbed.token"));
}

TEST(TokenCompareTest, EqualOnlyWhenEveryByteIs) {
  EXPECT_TRUE(tokens_equal("abc", "abc"));
  EXPECT_FALSE(tokens_equal("abc", "abd"));
  EXPECT_FALSE(tokens_equal("abc", "ab"));
  EXPECT_FALSE(tokens_equal("", "a"));
  EXPECT_TRUE(tokens_equal("", ""));
}

}  // namespace
}  // namespace testbed::server
