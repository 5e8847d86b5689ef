#include "src/planner/tse_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "src/control/control_options.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

using ::testing::HasSubstr;

control::ControlOptions Opts() {
  control::ControlOptions o;
  o.start_m = 1000.0;
  o.end_m = 5000.0;
  o.grid_step_m = 100.0;
  o.max_speed_mps = 60.0;
  return o;
}

std::string Error(const std::string& text) {
  try {
    ParseTseCsv(text, "t.csv", Opts());
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(TseIoTest, GroupsSnapshotsAndDropsRowsOutsideTheCorridor) {
  const TseReadResult r = ParseTseCsv(
      "time_s,position_m,speed_mps\n"
      "100,500,20\n100,1500,21\n100,2500,22\n100,6000,23\n"
      "160,1500,11\n160,2500,12.5\n",
      "t.csv", Opts());
  EXPECT_EQ(r.rows, 6u);
  EXPECT_EQ(r.ignored_outside, 2u);
  ASSERT_EQ(r.snapshots.size(), 2u);
  EXPECT_DOUBLE_EQ(r.snapshots[0].time_s, 100.0);
  EXPECT_EQ(r.snapshots[0].position_m, (std::vector<double>{1500, 2500}));
  EXPECT_EQ(r.snapshots[0].speed_mps, (std::vector<double>{21, 22}));
  EXPECT_EQ(r.snapshots[1].speed_mps, (std::vector<double>{11, 12.5}));
  EXPECT_EQ(r.snapshots[1].source, "t.csv:6: row 5");
}

TEST(TseIoTest, ColumnsInAnyOrder) {
  const TseReadResult r =
      ParseTseCsv("speed_mps,time_s,position_m\n20,100,1500\n", "t.csv", Opts());
  EXPECT_DOUBLE_EQ(r.snapshots[0].speed_mps[0], 20.0);
  EXPECT_DOUBLE_EQ(r.snapshots[0].position_m[0], 1500.0);
}

TEST(TseIoTest, EveryBadInputNamesFileRowAndColumn) {
  const std::string h = "time_s,position_m,speed_mps\n";
  EXPECT_THAT(Error(h + "100,1500,nan\n"),
              HasSubstr("t.csv:2: row 1, column 'speed_mps': value nan is not finite"));
  EXPECT_THAT(Error(h + "100,1500,20\n100,2500,-1\n"),
              HasSubstr("t.csv:3: row 2, column 'speed_mps': speed -1 m/s is negative"));
  EXPECT_THAT(Error(h + "100,1500,61\n"),
              HasSubstr("row 1, column 'speed_mps': speed 61 m/s exceeds "
                        "planner.max_speed_mps = 60"));
  EXPECT_THAT(Error(h + "100,2500,20\n100,1500,20\n"),
              HasSubstr("t.csv:3: row 2, column 'position_m': unsorted position 1500"));
  EXPECT_THAT(Error(h + "100,2500,20\n100,2500,20\n"),
              HasSubstr("row 2, column 'position_m': duplicate position 2500"));
  EXPECT_THAT(Error(h + "100,1500,20\n100,abc,20\n"),
              HasSubstr("t.csv:3: row 2, column 'position_m': not a number: 'abc'"));
  EXPECT_THAT(Error(h + "100,1500,20\n100,2500,\n"),
              HasSubstr("row 2, column 'speed_mps': empty field"));
  EXPECT_THAT(Error(h + "160,1500,20\n100,1500,20\n"),
              HasSubstr("row 2, column 'time_s': time 100 is earlier than 160"));
  EXPECT_THAT(Error(h + "100,1500,inf\n"), HasSubstr("column 'speed_mps'"));
  EXPECT_THAT(Error(""), HasSubstr("t.csv: empty file"));
  EXPECT_THAT(Error(h), HasSubstr("t.csv: no data rows"));
  EXPECT_THAT(Error("time_s,position_m,speed\n100,1500,20\n"),
              HasSubstr("t.csv:1: header: unknown column 'speed'"));
  EXPECT_THAT(Error("time_s,position_m\n100,1500\n"),
              HasSubstr("header: missing column 'speed_mps'"));
  EXPECT_THAT(Error(h + "100,1500,20,7\n"), HasSubstr("t.csv:2: row 1: 4 fields"));
  EXPECT_THAT(Error(h + "100,500,20\n"), HasSubstr("no segment inside the corridor"));
  EXPECT_THAT(Error(h + "100,500,20\n160,1500,20\n"),
              HasSubstr("t.csv:2: row 1: snapshot at time_s = 100 has no segment inside"));
}

TEST(TseIoTest, StaleSnapshotNamesRowAndColumn) {
  const TseReadResult r =
      ParseTseCsv("time_s,position_m,speed_mps\n1000,1500,20\n1000,2500,20\n", "t.csv", Opts());
  const control::ControlOptions o = Opts();  // max age 300 s
  EXPECT_NO_THROW(control::CheckFresh(r.snapshots.back(), 1300.0, o.max_snapshot_age_s));
  try {
    control::CheckFresh(r.snapshots.back(), 1300.5, o.max_snapshot_age_s);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("t.csv:2: row 1: column 'time_s': stale TSE"));
    EXPECT_THAT(e.what(), HasSubstr("planner.max_snapshot_age_s = 300"));
  }
  control::ControlOptions off = o;
  off.max_snapshot_age_s = 0.0;
  EXPECT_NO_THROW(control::CheckFresh(r.snapshots.back(), 1e12, off.max_snapshot_age_s));
}

TEST(TseIoTest, PingsAreCheckedCellByCell) {
  const std::string h = "vehicle_id,time_s,position_m,lane,speed_mps\n";
  const std::vector<Ping> p =
      ParsePingsCsv(h + "av1,100,1500,2,20.5\n\"av 2\",101,1600,3,0\n", "p.csv", Opts());
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[1].vehicle_id, "av 2");
  EXPECT_EQ(p[0].lane, 2);
  EXPECT_DOUBLE_EQ(p[0].speed_mps, 20.5);
  EXPECT_TRUE(ParsePingsCsv(h, "p.csv", Opts()).empty());  // header only: no pings
  auto err = [&](const std::string& rows) {
    try {
      ParsePingsCsv(h + rows, "p.csv", Opts());
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(err("av1,100,1500,two,20\n"), HasSubstr("p.csv:2: row 1, column 'lane': not a"));
  EXPECT_THAT(err("av1,100,1500,2.5,20\n"), HasSubstr("column 'lane': not an integer"));
  EXPECT_THAT(err(",100,1500,2,20\n"), HasSubstr("column 'vehicle_id': empty vehicle id"));
  EXPECT_THAT(err("av1,100,1500,2,99\n"), HasSubstr("column 'speed_mps': speed 99 m/s exceeds"));
  EXPECT_THAT(err("av1,nan,1500,2,9\n"), HasSubstr("column 'time_s': value nan is not finite"));
  // Two ids with one 64-bit key (a pair found by a collision search, tests/control/
  // tse_test.cc) would be fused as one vehicle: refused, naming both rows.
  EXPECT_THAT(err("99p9QqIXitC,100,1500,2,20\nav1,100,1600,2,20\nokgYGiCJRFG,101,1700,2,20\n"),
              HasSubstr("p.csv:4: row 3, column 'vehicle_id': vehicle ids '99p9QqIXitC' (row 1) "
                        "and 'okgYGiCJRFG' have the same 64-bit key (FNV-1a); rename one"));
  EXPECT_EQ(
      ParsePingsCsv(h + "99p9QqIXitC,100,1500,2,20\n99p9QqIXitC,101,1600,2,20\n", "p.csv", Opts())
          .size(),
      2u);  // one id twice is one vehicle
}

// Issue 27: pings may carry the AV's space gap to its leader (the density channel). Old
// files without the column load with no gaps; an empty cell is "no leader in range"; a
// negative, non-finite or absurd gap is refused naming row and column.
TEST(TseIoTest, GapColumnIsOptionalAndCheckedCellByCell) {
  const std::string h = "vehicle_id,time_s,position_m,lane,speed_mps,gap_m\n";
  const std::vector<Ping> p =
      ParsePingsCsv(h + "av1,100,1500,2,20.5,35.5\nav2,101,1600,3,0,\n", "p.csv", Opts());
  ASSERT_EQ(p.size(), 2u);
  EXPECT_DOUBLE_EQ(p[0].gap_m, 35.5);
  EXPECT_TRUE(std::isnan(p[1].gap_m));
  // Any column order; without the column, no gaps.
  const std::vector<Ping> q = ParsePingsCsv(
      "gap_m,vehicle_id,time_s,position_m,lane,speed_mps\n12,a,1,1500,1,3\n", "p.csv", Opts());
  EXPECT_DOUBLE_EQ(q[0].gap_m, 12.0);
  const std::vector<Ping> old = ParsePingsCsv(
      "vehicle_id,time_s,position_m,lane,speed_mps\nav1,100,1500,2,20.5\n", "p.csv", Opts());
  EXPECT_TRUE(std::isnan(old[0].gap_m));
  auto err = [&](const std::string& rows) {
    try {
      ParsePingsCsv(h + rows, "p.csv", Opts());
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(err("av1,100,1500,2,20,1\nav1,102,1560,2,20,-3\n"),
              HasSubstr("p.csv:3: row 2, column 'gap_m': gap -3 m is negative"));
  EXPECT_THAT(err("av1,100,1500,2,20,nan\n"),
              HasSubstr("row 1, column 'gap_m': gap nan is not finite"));
  EXPECT_THAT(err("av1,100,1500,2,20,inf\n"), HasSubstr("column 'gap_m': gap inf is not finite"));
  EXPECT_THAT(err("av1,100,1500,2,20,5000\n"),
              HasSubstr("row 1, column 'gap_m': gap 5000 m exceeds planner.max_gap_m = 300"));
  EXPECT_THAT(err("av1,100,1500,2,20,ten\n"), HasSubstr("column 'gap_m': not a number"));
}

}  // namespace
}  // namespace vsl::planner
