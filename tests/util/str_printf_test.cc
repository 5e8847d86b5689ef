// StrPrintf: the same text as printf, of any length.
#include "src/util/str_printf.h"

#include <gtest/gtest.h>

#include <string>

namespace vsl::util {
namespace {

TEST(StrPrintf, FormatsLikePrintfAtAnyLength) {
  EXPECT_EQ(StrPrintf("a=%d b=%.2f c=%s\n", 3, 0.125, "x"), "a=3 b=0.12 c=x\n");
  EXPECT_EQ(StrPrintf("%s", ""), "");
  const std::string long_name(5000, 'n');
  EXPECT_EQ(StrPrintf("<%s>", long_name.c_str()), "<" + long_name + ">");
}

}  // namespace
}  // namespace vsl::util
