// Tests of db/terminal_text.*: stored text shown on a terminal (issue 12.15c).
#include "db/terminal_text.h"

#include <gtest/gtest.h>

#include <string>

namespace testbed::db {
namespace {

TEST(TerminalText, EscapesControlCharacters) {
  EXPECT_EQ(terminal_safe(std::string("a\0b", 3)), "a\\0b");
  EXPECT_EQ(terminal_safe("\x1b[2J\x1b]0;title\x07"), "\\x1b[2J\\x1b]0;title\\x07");
  EXPECT_EQ(terminal_safe("tab\there\nnew\rret\x7f"), "tab\\there\\nnew\\rret\\x7f");
  EXPECT_EQ(terminal_safe("back\\slash"), "back\\\\slash");  // escapes stay unambiguous
  EXPECT_EQ(terminal_safe("\xc2\x9b"
                          "31m"),
            "\\u009b31m");  // C1 CSI, as UTF-8
}

TEST(TerminalText, KeepsPrintableUtf8AndEscapesWhatIsNotUtf8) {
  EXPECT_EQ(terminal_safe("circle-pentagon"), "circle-pentagon");
  EXPECT_EQ(terminal_safe("r\xc3\xa9sum\xc3\xa9 \xe2\x86\x92 \xf0\x9f\xa4\x96"),
            "r\xc3\xa9sum\xc3\xa9 \xe2\x86\x92 \xf0\x9f\xa4\x96");  // é → 🤖
  EXPECT_EQ(terminal_safe("\xc2\xa0"), "\xc2\xa0");                 // U+00A0: past the C1 range
  EXPECT_EQ(terminal_safe("\x9b"), "\\x9b");                        // a lone continuation byte
  EXPECT_EQ(terminal_safe("\xff\xfe"), "\\xff\\xfe");
  EXPECT_EQ(terminal_safe("\xc0\xaf"), "\\xc0\\xaf");           // overlong '/'
  EXPECT_EQ(terminal_safe("\xed\xa0\x80"), "\\xed\\xa0\\x80");  // a surrogate
  EXPECT_EQ(terminal_safe("abc\xe2\x86"), "abc\\xe2\\x86");     // cut short
}

TEST(TerminalText, ColumnsPadAndCutWithoutSplittingAnything) {
  EXPECT_EQ(column("abc", 6), "abc   ");
  EXPECT_EQ(column("abcdefgh", 4), "abcd");
  EXPECT_EQ(column("\xc3\xa9\xc3\xa9\xc3\xa9", 2), "\xc3\xa9\xc3\xa9");  // code points, not bytes
  EXPECT_EQ(column("ab\x1b"
                   "cd",
                   4),
            "ab  ");  // \x1b takes 4 columns: left out whole
  EXPECT_EQ(column("ab\x1b"
                   "cd",
                   6),
            "ab\\x1b");
  EXPECT_EQ(column(std::string("a\0b", 3), 5), "a\\0b ");
  EXPECT_EQ(column("", 3), "   ");
}

}  // namespace
}  // namespace testbed::db
