// `vsl microsim`'s experiment pieces: the config read once, the --controller expansion and
// its refusals, --seeds, the output stem and the timing lines (the runs themselves:
// tests/tools/microsim_cli_test.cc).
#include "src/closed_loop/microsim_experiment.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "src/util/input_error.h"
#include "tests/util/error_of.h"

namespace vsl::closed_loop {
namespace {

using ::testing::HasSubstr;

const std::string kConfig = std::string(VSL_SOURCE_DIR) + "/configs/microsim.toml";

using ::vsl::test::ErrorOf;

TEST(MicrosimExperiment, LoadsTheConfigOnceWithOverrides) {
  const MicrosimExperiment e = LoadMicrosimExperiment(kConfig, {"policy.lane_scale=2"}, true);
  EXPECT_EQ(e.setup.lane_scale, 2.0);
  EXPECT_FALSE(e.setup.sim.output.figures);
  EXPECT_THAT(e.config_toml, HasSubstr("lane_scale = 2"));
  EXPECT_THAT(ErrorOf([] { LoadMicrosimExperiment(kConfig, {"policy.lane_scale=0"}, false); }),
              HasSubstr("lane_scale"));
  EXPECT_THAT(ErrorOf([] { LoadMicrosimExperiment(kConfig, {"nosuch.key=1"}, false); }),
              HasSubstr("nosuch"));
}

// [policy] path (issue 26): --controller policy runs the world's own policy unless --policy
// names another; an empty path needs --policy, a missing file names the key and its line.
TEST(MicrosimExperiment, PolicyPathDefaultsToTheWorldsOwnPolicy) {
  const MicrosimExperiment e = LoadMicrosimExperiment(kConfig, {}, true);
  EXPECT_EQ(e.policy_path, "checkpoints/microsim/policy.pt");
  EXPECT_EQ(ResolveMicrosimPolicy(e, "other.pt"), "other.pt");  // --policy wins, unchecked here
  MicrosimExperiment abs = e;
  abs.policy_path = std::string(VSL_SOURCE_DIR) + "/" + e.policy_path;
  EXPECT_EQ(ResolveMicrosimPolicy(abs, ""), abs.policy_path);
  const MicrosimExperiment none = LoadMicrosimExperiment(kConfig, {"policy.path=\"\""}, true);
  EXPECT_THAT(ErrorOf([&] { ResolveMicrosimPolicy(none, ""); }), HasSubstr("--policy is required"));
  const MicrosimExperiment gone =
      LoadMicrosimExperiment(kConfig, {"policy.path=\"no/such/policy.pt\""}, true);
  const std::string err = ErrorOf([&] { ResolveMicrosimPolicy(gone, ""); });
  EXPECT_THAT(err, HasSubstr("key 'policy.path'"));
  EXPECT_THAT(err, HasSubstr("--set"));  // where the value came from
  EXPECT_THAT(err, HasSubstr("no file 'no/such/policy.pt'"));
  EXPECT_THAT(ErrorOf([] { LoadMicrosimExperiment(kConfig, {"policy.path=3"}, true); }),
              HasSubstr("policy.path"));
}

TEST(MicrosimExperiment, ExpandsSweepAndRefusesDuplicatesAndOutOfBoundConstants) {
  const MicrosimExperiment e = LoadMicrosimExperiment(kConfig, {}, true);
  ASSERT_LT(e.action.rho_b_min_veh_per_m, e.action.rho_b_max_veh_per_m);
  const auto cs = ExpandMicrosimControllers({"none", "sweep"}, e, 3, kConfig);
  ASSERT_EQ(cs.size(), 5u);  // the shipped "off" band adds constant:off (issue 26)
  EXPECT_EQ(cs[0].name, "none");
  EXPECT_EQ(cs[1].kind, control::ControllerKind::kConstant);
  EXPECT_EQ(cs[1].rho_b, e.action.rho_b_min_veh_per_m);
  EXPECT_EQ(cs[3].rho_b, e.action.rho_b_max_veh_per_m);
  EXPECT_TRUE(cs[4].off());
  const MicrosimExperiment plain =
      LoadMicrosimExperiment(kConfig, {"action.off_band_veh_per_m=0"}, true);
  EXPECT_EQ(ExpandMicrosimControllers({"sweep"}, plain, 3, kConfig).size(), 3u);
  // A constant of the sweep given again (the tokens themselves are distinct).
  EXPECT_THAT(ErrorOf([&] {
                ExpandMicrosimControllers({"sweep", "constant:0.0654"}, e, 3, kConfig);
              }),
              HasSubstr("--controller constant:0.0654 given twice"));
  EXPECT_THAT(ErrorOf([&] { ExpandMicrosimControllers({"constant:9"}, e, 0, kConfig); }),
              HasSubstr("action.rho_b_min_veh_per_m / rho_b_max_veh_per_m of " + kConfig));
  MicrosimExperiment probe = e;
  probe.setup.sim.av.probe_speeds_mps = {20.0};
  EXPECT_THAT(ErrorOf([&] { ExpandMicrosimControllers({"mpc"}, probe, 0, kConfig); }),
              HasSubstr("probe runs fix every AV's target; use --controller none, not mpc"));
  EXPECT_EQ(ExpandMicrosimControllers({"none"}, probe, 0, kConfig).size(), 1u);
}

TEST(MicrosimExperiment, SeedsAndStem) {
  EXPECT_EQ(ParseSeeds("1,2,30"), (std::vector<int64_t>{1, 2, 30}));
  EXPECT_THAT(ErrorOf([] { ParseSeeds("1,1"); }), HasSubstr("seed 1 given twice"));
  EXPECT_THAT(ErrorOf([] { ParseSeeds("1,x"); }), HasSubstr("got '1,x'"));
  EXPECT_THAT(ErrorOf([] { ParseSeeds("-1"); }), HasSubstr("[0, 2^31)"));
  EXPECT_THAT(ErrorOf([] { ParseSeeds(""); }), HasSubstr("empty list"));
  EXPECT_EQ(OutputStem("/tmp/m.h5"), "/tmp/m");
  EXPECT_EQ(OutputStem("m"), "m");
  EXPECT_EQ(OutputStem(".h5"), ".h5");
}

TEST(MicrosimExperiment, TimingLines) {
  microsim::RunMetrics m;
  m.vehicle_steps = 1000;
  microsim::RunCounts k;
  k.departed = 7;
  k.collisions = 2;
  k.max_decel_av_mps2 = 3.25;
  const std::string s = FormatTimingLines("none", 3, m, k, 4.0);
  EXPECT_EQ(s.substr(0, s.find('\n') + 1),
            "timing controller=none seed=3 wall_s=4.00 vehicle_steps=1000 "
            "vehicle_steps_per_s=250 departed=7 pending_end=0 pending_max=0\n");
  EXPECT_THAT(s, HasSubstr("\nsafety controller=none seed=3 collisions=2 "));
  EXPECT_THAT(s, HasSubstr(" max_decel_av_mps2=3.25 "));
  EXPECT_EQ(s.back(), '\n');
}

}  // namespace
}  // namespace vsl::closed_loop
