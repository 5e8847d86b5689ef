// The structural check of policy archives (policy_archive.h): valid archives pass, damaged
// ones are refused with the entry named, before LibTorch sees them.
#include "src/planner/policy_archive.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <string>

#include "src/planner/policy.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

using ::testing::HasSubstr;

std::string Slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string Message(const std::string& bytes) {
  try {
    CheckPolicyArchive(bytes, "p.pt");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

const std::string kShipped = std::string(VSL_SOURCE_DIR) + "/checkpoints/default/policy.pt";

TEST(PolicyArchive, ShippedAndSyntheticPoliciesPass) {
  EXPECT_NO_THROW(CheckPolicyArchive(Slurp(kShipped), "policy.pt"));
  const std::string demo = ::testing::TempDir() + "/archive_demo.pt";
  WriteSyntheticPolicy(demo, {-1000.0, 0.0, 500.0}, 0.05, 0.3);
  EXPECT_NO_THROW(CheckPolicyArchive(Slurp(demo), "demo.pt"));
}

TEST(PolicyArchive, DamagedEntryIsRefusedByItsCrc) {
  std::string b = Slurp(kShipped);
  const size_t at = b.find("archive/data.pkl");  // first occurrence: the local header name
  ASSERT_NE(at, std::string::npos);
  b[at + 16 + 40] ^= 0x5a;  // a byte of the entry's data
  EXPECT_THAT(Message(b), HasSubstr("CRC-32 mismatch"));
}

TEST(PolicyArchive, TruncatedOrForeignFilesAreRefused) {
  const std::string b = Slurp(kShipped);
  EXPECT_THAT(Message(b.substr(0, b.size() / 2)), HasSubstr("corrupt policy archive"));
  EXPECT_THAT(Message("not a zip"), HasSubstr("too short"));
  EXPECT_THAT(Message(std::string(4096, 'x')), HasSubstr("end-of-central-directory"));
}

TEST(PolicyArchive, TheFuzzedThreeGigabyteInputFailsFastThroughLoad) {
  const std::string p =
      std::string(VSL_SOURCE_DIR) + "/tests/fuzz/regressions/policy/oom_pickle_length_3p4gb.pt";
  try {
    TorchPolicy::Load(p);
    ADD_FAILURE() << "loaded";
  } catch (const InputError& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("corrupt policy archive"));
  }
}

TEST(PickleLengths, ValidStreamsPassAndLengthsPastTheEndThrow) {
  // PROTO 2, BINUNICODE "abc", STOP.
  const unsigned char ok[] = {0x80, 2, 'X', 3, 0, 0, 0, 'a', 'b', 'c', '.'};
  EXPECT_NO_THROW(CheckPickleLengths(ok, sizeof ok, "ok.pkl"));
  // The same opcode claiming 2^31 - 1 bytes.
  const unsigned char bad[] = {0x80, 2, 'X', 0xff, 0xff, 0xff, 0x7f, 'a', 'b', 'c', '.'};
  try {
    CheckPickleLengths(bad, sizeof bad, "bad.pkl");
    ADD_FAILURE() << "no throw";
  } catch (const InputError& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("claims 2147483647 bytes"));
  }
  // GLOBAL with its text lines, BININT1, then an opcode the walk does not know: accepted.
  const unsigned char lines[] = {'c', 'm', '\n', 'n', '\n', 'K', 7, 0xff, 0xff};
  EXPECT_NO_THROW(CheckPickleLengths(lines, sizeof lines, "lines.pkl"));
  const unsigned char cut[] = {'c', 'm', '\n', 'n'};
  EXPECT_THROW(CheckPickleLengths(cut, sizeof cut, "cut.pkl"), InputError);
}

}  // namespace
}  // namespace vsl::planner
