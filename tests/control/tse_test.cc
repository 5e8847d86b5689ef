#include "src/control/tse.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "src/util/input_error.h"

namespace vsl::control {
namespace {

using ::testing::HasSubstr;

// The key is FNV-1a 64 of the id string (the hash fusion ordered groups by before issue 29).
TEST(VehicleKey, IsFnv1aOfTheIdStringAndOfNumberIsItsDecimalString) {
  EXPECT_EQ(VehicleKey("").value(), 0xcbf29ce484222325ull);   // FNV-1a 64's offset basis
  EXPECT_EQ(VehicleKey("a").value(), 0xaf63dc4c8601ec8cull);  // the published test vector
  EXPECT_EQ(VehicleKey("foobar").value(), 0x85944171f73967e8ull);
  EXPECT_EQ(Ping{}.vehicle_id, VehicleKey(""));
  for (int64_t id :
       {int64_t{0}, int64_t{7}, int64_t{-12}, int64_t{1234567890123}, INT64_MAX, INT64_MIN})
    EXPECT_EQ(VehicleKey::OfNumber(id), VehicleKey(std::to_string(id))) << id;
}

// The env's ids (decimal, counting up from 0 in each episode) never share a key, so that
// fusing keys groups and orders exactly as fusing the strings did. 0 .. 10^7 - 1 were
// checked once; this covers the first 2^20.
TEST(VehicleKey, TheEnvsDecimalIdsHaveDistinctKeys) {
  constexpr int64_t kIds = int64_t{1} << 20;
  std::vector<uint64_t> keys(kIds);
  for (int64_t i = 0; i < kIds; ++i) {
    keys[i] = VehicleKey::OfNumber(i).value();
    if (i % 9973 == 0) {
      ASSERT_EQ(keys[i], VehicleKey(std::to_string(i)).value());
    }
  }
  std::sort(keys.begin(), keys.end());
  EXPECT_EQ(std::adjacent_find(keys.begin(), keys.end()), keys.end());
}

// Two 11-character ids with one FNV-1a 64 key, found by a parallel collision search (van
// Oorschot and Wiener 1999; 5.7e9 evaluations, about a minute on one core): the pair the
// registry must refuse.
constexpr char kCollidingA[] = "99p9QqIXitC";
constexpr char kCollidingB[] = "okgYGiCJRFG";

TEST(VehicleKey, DifferentIdsCanShareAKey) {
  EXPECT_EQ(VehicleKey(kCollidingA), VehicleKey(kCollidingB));
  EXPECT_EQ(VehicleKey(kCollidingA).value(), 0x1a48469100da4777ull);
  EXPECT_NE(VehicleKey(kCollidingA), VehicleKey("99p9QqIXitD"));
}

TEST(VehicleKeyRegistry, RefusesASecondIdWithTheSameKeyAndNamesTheFirst) {
  VehicleKeyRegistry r;
  VehicleKey k;
  EXPECT_EQ(r.Add(kCollidingA, 4, &k), nullptr);
  EXPECT_EQ(k, VehicleKey(kCollidingA));
  EXPECT_EQ(r.Add(kCollidingA, 9, &k), nullptr);  // the same id again is the same vehicle
  EXPECT_EQ(r.Add("av7", 5, &k), nullptr);
  EXPECT_EQ(k, VehicleKey("av7"));
  const VehicleKeyRegistry::Entry* clash = r.Add(kCollidingB, 11, &k);
  ASSERT_NE(clash, nullptr);
  EXPECT_EQ(clash->id, kCollidingA);
  EXPECT_EQ(clash->where, 4u);  // where the first one was seen, not a later repeat
  r.Clear();
  EXPECT_EQ(r.Add(kCollidingB, 0, &k), nullptr);
}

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
