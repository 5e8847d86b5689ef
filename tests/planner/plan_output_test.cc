#include "src/planner/plan_output.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "src/io/hdf5_io.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string TempDir(const std::string& stem) {
  const std::string d =
      ::testing::TempDir() + "/plan_output_" + std::to_string(::getpid()) + "_" + stem;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Two lanes given out of label order (3 then 1), three grid points.
Plan SmallPlan() {
  Plan p;
  p.published_at = 1700000000.04;
  p.tse_time_s = 1699999990.0;
  p.grid_x = {0.0, 100.0, 1234.04};
  for (int lane : {3, 1}) {
    LanePlan L;
    L.lane_num = lane;
    L.raw_mps = L.fused_mps = L.smoothed_mps = {30.0, 29.0, 28.0};
    L.density_veh_per_m = {0.0, 0.01, 0.02};
    L.target_mps = {24.6, lane == 3 ? 15.25 : 7.0, 0.04};
    L.max_headway = {0, lane == 3 ? 2 : 1, 0};
    design::TrackedFrontier f;
    f.type = design::FrontierType::kStanding;
    f.position_m = 100.0;
    L.bottleneck.frontiers.push_back(f);
    if (lane == 3) L.bottleneck.standing_bottleneck_m = 100.0;
    p.lanes.push_back(L);
  }
  return p;
}

TEST(PlanOutputTest, JsonIsTheCirclesFormatExactly) {
  const std::string text = PlanToJson(SmallPlan());
  const nlohmann::json j = nlohmann::json::parse(text);
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 6u);
  const char* keys[] = {"position", "lane_num", "target_speed", "max_headway", "published_at"};
  for (const auto& r : j) {
    ASSERT_TRUE(r.is_object());
    EXPECT_EQ(r.size(), 5u);
    for (const char* k : keys) {
      ASSERT_TRUE(r.contains(k)) << k;
      EXPECT_TRUE(r[k].is_string()) << k;
    }
    EXPECT_EQ(r["published_at"], "1700000000.0");
  }
  // Sorted by lane (numerically), then position.
  const char* want[6][4] = {{"0.0", "1", "24.6", "0"},    {"100.0", "1", "7.0", "1"},
                            {"1234.0", "1", "0.0", "0"},  {"0.0", "3", "24.6", "0"},
                            {"100.0", "3", "15.2", "2"},  {"1234.0", "3", "0.0", "0"}};
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(j[i]["position"], want[i][0]) << i;
    EXPECT_EQ(j[i]["lane_num"], want[i][1]) << i;
    EXPECT_EQ(j[i]["target_speed"], want[i][2]) << i;
    EXPECT_EQ(j[i]["max_headway"], want[i][3]) << i;
  }
  // Field order within a record as in DESIGN.md section 8.
  EXPECT_LT(text.find("\"position\""), text.find("\"lane_num\""));
  EXPECT_LT(text.find("\"lane_num\""), text.find("\"target_speed\""));
  EXPECT_LT(text.find("\"target_speed\""), text.find("\"max_headway\""));
  EXPECT_LT(text.find("\"max_headway\""), text.find("\"published_at\""));
}

TEST(PlanOutputTest, FailedWriteLeavesThePreviousPlanByteIdentical) {
  const std::string d = TempDir("atomic");
  const std::string json = d + "/speed_planner.json";
  WritePlanOutputs(SmallPlan(), json, "", "");
  const std::string before = Slurp(json);
  ASSERT_FALSE(before.empty());
  Plan other = SmallPlan();
  other.published_at += 60.0;
  // The profile cannot be written (its directory does not exist): nothing is replaced.
  EXPECT_ANY_THROW(WritePlanOutputs(other, json, d + "/missing/p.csv", ""));
  EXPECT_EQ(Slurp(json), before);
  // Unknown profile extension: InputError, nothing replaced either.
  EXPECT_THROW(WritePlanOutputs(other, json, d + "/p.txt", ""), InputError);
  EXPECT_EQ(Slurp(json), before);
  for (const auto& e : fs::directory_iterator(d))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  // A successful write replaces it.
  WritePlanOutputs(other, json, d + "/p.csv", "");
  EXPECT_NE(Slurp(json), before);
  EXPECT_EQ(Slurp(json), PlanToJson(other));
}

TEST(PlanOutputTest, ProfileCsvAndHdf5HoldEveryStage) {
  const std::string d = TempDir("profile");
  const Plan p = SmallPlan();
  WritePlanOutputs(p, d + "/plan.json", d + "/p.csv", "");
  const std::string csv = Slurp(d + "/p.csv");
  EXPECT_THAT(csv, ::testing::HasSubstr("# lane 3: standing_bottleneck_m=100"));
  EXPECT_THAT(csv, ::testing::HasSubstr("# lane 1: standing_bottleneck_m=none"));
  EXPECT_THAT(csv, ::testing::HasSubstr(
                       "lane_num,position_m,raw_mps,fused_mps,smoothed_mps,density_veh_per_m,"
                       "target_speed_mps,max_headway\n1,0,30,30,30,0,24.6,0\n"));

  WritePlanOutputs(p, d + "/plan.json", d + "/p.h5", "[planner]\n");
  io::H5File f = io::H5File::Open(d + "/p.h5");
  EXPECT_EQ(f.ReadDataset("/x").data, p.grid_x);
  EXPECT_EQ(f.ReadDataset("/lane_3/target_speed_mps").data, p.lanes[0].target_mps);
  EXPECT_EQ(f.ReadDataset("/lane_1/max_headway").data, (std::vector<double>{0, 1, 0}));
  EXPECT_DOUBLE_EQ(f.ReadDoubleAttr("/lane_3", "standing_bottleneck_m"), 100.0);
  EXPECT_TRUE(std::isnan(f.ReadDoubleAttr("/lane_1", "standing_bottleneck_m")));
  EXPECT_EQ(f.ReadDataset("/lane_3/frontiers/type").data, (std::vector<double>{1}));
  EXPECT_EQ(f.ReadStringAttr("/", "config"), "[planner]\n");
}

TEST(PlanOutputTest, ProfileFormatByExtension) {
  EXPECT_EQ(ProfileFormatFor("a/B.H5", "--out-profile"), ProfileFormat::kHdf5);
  EXPECT_EQ(ProfileFormatFor("x.hdf5", "--out-profile"), ProfileFormat::kHdf5);
  EXPECT_EQ(ProfileFormatFor("x.csv", "--out-profile"), ProfileFormat::kCsv);
  EXPECT_THROW(ProfileFormatFor("x.json", "--out-profile"), InputError);
}

}  // namespace
}  // namespace vsl::planner
