// Tests of src/io/csv.{h,cc} (kept with the planner tests, its only user so far).
#include "src/io/csv.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "src/util/input_error.h"

namespace vsl::io {
namespace {

using ::testing::HasSubstr;

TEST(CsvTest, ParsesQuotedFieldsBlankLinesAndCrLf) {
  const CsvDocument d = CsvDocument::Parse(
      "\xEF\xBB\xBF" "a, b\r\n\r\n 1 ,\"x, \"\"y\"\"\"\r\n2,z\n\n", "f.csv", {"b", "a"});
  ASSERT_EQ(d.rows(), 2u);
  EXPECT_EQ(d.String(0, 0), "x, \"y\"");
  EXPECT_DOUBLE_EQ(d.Double(0, 1), 1.0);
  EXPECT_EQ(d.line(1), 4u);
  EXPECT_EQ(d.Int(1, 1), 2);
  EXPECT_EQ(d.Where(1, 0), "f.csv:4: row 2, column 'b'");
}

TEST(CsvTest, StrictHeaderAndRows) {
  auto err = [](const std::string& text) {
    try {
      CsvDocument::Parse(text, "f.csv", {"a", "b"});
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(err(""), HasSubstr("f.csv: empty file"));
  EXPECT_THAT(err("\n  \n"), HasSubstr("f.csv: empty file"));
  EXPECT_THAT(err("a,b,a\n"), HasSubstr("f.csv:1: header: duplicate column 'a'"));
  EXPECT_THAT(err("a\n"), HasSubstr("missing column 'b'"));
  EXPECT_THAT(err("a,c\n"), HasSubstr("unknown column 'c'"));
  EXPECT_THAT(err("a,b\n1\n"), HasSubstr("f.csv:2: row 1: 1 fields, the header has 2"));
  EXPECT_THAT(err("a,b\n1,\"2\n"), HasSubstr("f.csv:2: unterminated quoted field"));
  EXPECT_EQ(err("a,b\n"), "no error");
}

TEST(CsvTest, NumbersAreStrict) {
  const CsvDocument d =
      CsvDocument::Parse("a\n1e3\n 12abc\n\n1e999\n3.0\n", "f.csv", {"a"});
  EXPECT_DOUBLE_EQ(d.Double(0, 0), 1000.0);
  EXPECT_THROW(d.Double(1, 0), InputError);
  try {
    d.Double(2, 0);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("f.csv:5: row 3, column 'a': number out of range"));
  }
  EXPECT_EQ(d.Int(3, 0), 3);
  EXPECT_THROW(d.Int(1, 0), InputError);
}

TEST(CsvTest, MissingFileIsInputError) {
  EXPECT_THROW(CsvDocument::Load("/nonexistent/x.csv", {"a"}), InputError);
}

}  // namespace
}  // namespace vsl::io
