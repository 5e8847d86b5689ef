#include "src/microsim/target_figure.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>

namespace vsl::microsim {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// Two updates on a grid 0, 1000, 2000 m; a site at 2000 m in the second, a buffer in the first.
TargetLog TwoUpdates() {
  TargetLog log;
  log.t_s = {60.0, 120.0};
  log.grid_m = {0.0, 1000.0, 2000.0};
  log.target_mps = {30.0, 20.0, 10.0, 30.0, 30.0, 25.0};
  log.max_headway = {0, 0, 0, 0, 0, 0};
  log.rho_b_veh_per_m = {0.2, kNan};
  log.bottleneck_m = {kNan, 2000.0};
  log.buffer_start_m = {500.0, kNan};
  log.buffer_speed_mps = {6.0, kNan};
  return log;
}

TEST(TargetFigureTest, TargetsAtApproachInterpolatesTheGridAndMarksTheBuffer) {
  const ApproachSeries s = TargetsAtApproach(TwoUpdates(), {500.0, 2500.0});
  EXPECT_DOUBLE_EQ(s.bottleneck_m, 2000.0);
  ASSERT_EQ(s.target_mps.size(), 2u);
  // 1500 m: halfway between 20 and 10, then between 30 and 25.
  EXPECT_DOUBLE_EQ(s.target_mps[0][0], 15.0);
  EXPECT_DOUBLE_EQ(s.target_mps[0][1], 27.5);
  // -500 m lies before the grid: its first point.
  EXPECT_DOUBLE_EQ(s.target_mps[1][0], 30.0);
  EXPECT_EQ(s.buffer_mps, (std::vector<double>{6.0, 0.0}));
  EXPECT_EQ(s.buffer_updates, 1);
}

TEST(TargetFigureTest, EmptyAndInconsistentLogs) {
  EXPECT_TRUE(TargetsAtApproach(TargetLog{}, {500.0}).t_s.empty());
  TargetLog bad = TwoUpdates();
  bad.target_mps.pop_back();
  EXPECT_THROW(TargetsAtApproach(bad, {500.0}), std::invalid_argument);
  // No site logged: the grid's end stands in for the bottleneck.
  TargetLog none = TwoUpdates();
  none.bottleneck_m = {kNan, kNan};
  EXPECT_DOUBLE_EQ(TargetsAtApproach(none, {0.0}).bottleneck_m, 2000.0);
}

TEST(TargetFigureTest, WritesThePngOnlyForRunsWithPlanUpdates) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / "vsl_target_figure_test";
  std::filesystem::create_directories(dir);
  RunRecord r;
  r.controller = "constant:off";
  WriteTargetFigure((dir / "none.png").string(), r);
  EXPECT_FALSE(std::filesystem::exists(dir / "none.png"));
  r.targets = TwoUpdates();
  WriteTargetFigure((dir / "run.png").string(), r);
  EXPECT_GT(std::filesystem::file_size(dir / "run.png"), 1000u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace vsl::microsim
