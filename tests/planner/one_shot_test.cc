// One-shot planning (`vsl plan --tse`, vsl.plan): controller checks, the plan of a TSE file.
#include "src/planner/one_shot.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "src/io/config.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

constexpr double kT0 = 1700000000.0;

control::ControlOptions PlannerOptions() {
  io::Config cfg = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/planner.toml");
  control::ControlOptions o = control::ParseControlOptions(cfg);
  cfg.CheckAllKeysUsed();
  return o;
}

// Three snapshots with a queue (6 m/s) on [8000, 9000] m: a standing bottleneck at 9000 m.
std::string WriteTse() {
  const std::string path = ::testing::TempDir() + "/one_shot_tse.csv";
  std::ofstream f(path, std::ios::trunc);
  f.precision(12);
  f << "time_s,position_m,speed_mps\n";
  for (double t : {kT0, kT0 + 60, kT0 + 120})
    for (double x = 250.0; x < 15000.0; x += 500.0)
      f << t << "," << x << "," << (x >= 8000 && x <= 9000 ? 6.0 : 28.0) << "\n";
  return path;
}

TEST(OneShot, ControllerChecksComeFirst) {
  EXPECT_THROW(ParsePlanController("none", true), InputError);
  EXPECT_THROW(ParsePlanController("sweep", true), InputError);
  EXPECT_THROW(ParsePlanController("policy", false), InputError);
  EXPECT_EQ(ParsePlanController("mpc", false).kind, control::ControllerKind::kMpc);
  EXPECT_EQ(ParsePlanController("constant:0.2", false).kind, control::ControllerKind::kConstant);
}

TEST(OneShot, ConstantControllerPlansTheStandingBottleneck) {
  const control::ControlOptions opts = PlannerOptions();
  const PlannerSetup setup = SetUpPlanner(opts, ParsePlanController("constant:0.2", false), "");
  ASSERT_TRUE(setup.policy);
  control::ControlPipeline pipeline = MakePlannerPipeline(opts, setup);
  OneShotRequest req;
  req.tse_path = WriteTse();
  req.now = kT0 + 150;
  const OneShotResult r = PlanOnce(pipeline, setup.policy.get(), opts, req);
  EXPECT_EQ(r.tse.snapshots.size(), 3u);
  EXPECT_EQ(r.now, kT0 + 150);
  ASSERT_FALSE(r.plan.lanes.empty());
  ASSERT_FALSE(r.plan.lanes[0].sites.empty());
  EXPECT_NEAR(r.plan.lanes[0].sites.back().x_m, 9000.0, 1e-6);
  // A stale snapshot is refused, naming the file.
  req.now = kT0 + 1e6;
  control::ControlPipeline fresh = MakePlannerPipeline(opts, setup);
  try {
    PlanOnce(fresh, setup.policy.get(), opts, req);
    FAIL() << "a stale snapshot was planned on";
  } catch (const InputError& e) {
    SUCCEED() << e.what();
  }
}

}  // namespace
}  // namespace vsl::planner
