#include "src/control/tse.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "src/util/input_error.h"

namespace vsl::control {
namespace {

using ::testing::HasSubstr;

TEST(CheckFresh, RefusesASnapshotOlderThanTheLimitNamingIt) {
  TseSnapshot s;
  s.time_s = 1000.0;
  s.source = "t.csv:2: row 1";
  EXPECT_NO_THROW(CheckFresh(s, 1300.0, 300.0));  // exactly at the limit
  try {
    CheckFresh(s, 1300.5, 300.0);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("t.csv:2: row 1: column 'time_s': stale TSE"));
    EXPECT_THAT(e.what(), HasSubstr("300.5 s old"));
    EXPECT_THAT(e.what(), HasSubstr("planner.max_snapshot_age_s = 300"));
  }
  EXPECT_NO_THROW(CheckFresh(s, 1e12, 0.0));  // 0 disables the check
}

}  // namespace
}  // namespace vsl::control
