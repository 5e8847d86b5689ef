// The shared tables of a microsim config (issue 26): the guard of `vsl microsim` gets the
// site parameters `vsl analyze` states, through the same builder and the same function.
#include "src/closed_loop/microsim_config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "src/control/pipeline.h"
#include "src/util/input_error.h"

namespace vsl::closed_loop {
namespace {

using ::testing::HasSubstr;

struct Loaded {
  io::Config cfg;
  microsim::MicrosimOptions sim;
  MicrosimAction action;
  control::ControlOptions plan;
};

Loaded Load(const std::string& name, const std::vector<std::string>& sets) {
  Loaded l{
      io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/" + name, sets), {}, {}, {}};
  l.sim = microsim::ParseMicrosimOptions(l.cfg);
  l.action = ParseMicrosimAction(l.cfg);
  l.plan = ParseMicrosimPlan(l.cfg, l.sim, l.action);
  return l;
}

// Issue 26, "do no harm": each shipped world runs its own policy with the "off" band it was
// trained with (its training config, checkpoints/<stem>/config.toml), so the guard is on,
// and closed at the weave in both worlds; below it the gap opener with the release region
// (the settings of docs/results.md, "SUMO, smoothing with the buffer off").
TEST(MicrosimConfig, ShippedConfigsGuardTheirOwnPolicies) {
  struct World {
    const char* config;
    const char* stem;
    std::vector<double> release_m;
    double reference_time_constant_s;
  };
  for (const World& w : {World{"microsim.toml", "microsim", {8000.0, 11000.0}, 30.0},
                         World{"microsim_4lane.toml", "microsim_4lane", {7000.0, 11000.0}, 60.0}}) {
    SCOPED_TRACE(w.config);
    const Loaded l = Load(w.config, {});
    const io::Config trained = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/checkpoints/" +
                                                    w.stem + "/config.toml");
    const io::ConfigTable a = *trained.root().GetTable("action");
    EXPECT_EQ(l.action.rho_b_min_veh_per_m, a.GetDouble("rho_b_min_veh_per_m"));
    EXPECT_EQ(l.action.rho_b_max_veh_per_m, a.GetDouble("rho_b_max_veh_per_m"));
    EXPECT_EQ(l.action.off_band_veh_per_m, a.GetDouble("off_band_veh_per_m"));
    EXPECT_GT(l.action.off_band_veh_per_m, 0.0);
    EXPECT_TRUE(l.plan.guard.enabled);
    control::ControlPipeline pipe(l.plan, control::TargetMode::kDesign, {0.0});
    ASSERT_TRUE(pipe.guard().has_value());
    EXPECT_FALSE(pipe.guard()->positive());  // no buffer can gain there: "off"
    EXPECT_EQ(l.sim.av_controller.mode, microsim::AvControlMode::kGapOpener);
    EXPECT_EQ(l.sim.av_controller.release_region_m, w.release_m);
    EXPECT_EQ(l.sim.av_controller.gap_opener.reference_time_constant_s,
              w.reference_time_constant_s);
    const io::ConfigTable p = *l.cfg.root().GetTable("policy");
    EXPECT_EQ(p.GetString("path"), std::string("checkpoints/") + w.stem + "/policy.pt");
    EXPECT_TRUE(
        std::filesystem::is_regular_file(std::string(VSL_SOURCE_DIR) + "/" + p.GetString("path")));
    // --set guard.enabled=false gives the rows measured before the band (the constants).
    EXPECT_FALSE(Load(w.config, {"guard.enabled=false"}).plan.guard.enabled);
  }
}

// The four-lane weave: the guard's bound is AnalyzeControllability's for the same input
// (what `vsl analyze` prints), and negative: the planner lays no buffer there.
TEST(MicrosimConfig, TheGuardIsTheBoundOfVslAnalyze) {
  const Loaded l = Load("microsim_4lane.toml",
                        {"action.off_band_veh_per_m=0.02", "action.rho_b_min_veh_per_m=0.15",
                         "action.rho_b_max_veh_per_m=0.3"});
  ASSERT_TRUE(l.plan.guard.enabled);
  const double q_drop = control::ParseDroppedDischarge(l.cfg, l.plan.design);
  const design::ControllabilityInput in = MicrosimSiteInput(l.sim, l.plan.design, q_drop);
  EXPECT_EQ(in.through_share, 0.9);
  EXPECT_GT(in.joining_veh_per_s, 0.0);
  const design::ControllabilityReport r = design::AnalyzeControllability(in);
  control::ControlPipeline pipe(l.plan, control::TargetMode::kDesign, {0.0});
  ASSERT_TRUE(pipe.guard().has_value());
  EXPECT_EQ(pipe.guard()->best_meter_flow_veh_per_s, r.best_meter_flow_veh_per_s);
  EXPECT_EQ(pipe.guard()->rate_gain_veh_per_s, r.best_meter_flow_veh_per_s - q_drop);
  EXPECT_LT(pipe.guard()->rate_gain_pct, -1.0);
  EXPECT_FALSE(pipe.guard()->positive());
  // [guard] enabled = false keeps the buffer whatever the band.
  const Loaded u = Load("microsim_4lane.toml",
                        {"action.off_band_veh_per_m=0.02", "action.rho_b_min_veh_per_m=0.15",
                         "action.rho_b_max_veh_per_m=0.3", "guard.enabled=false"});
  EXPECT_FALSE(u.plan.guard.enabled);
}

TEST(MicrosimConfig, OneLaneIsClosedByThePlatoonLock) {
  const Loaded l = Load("microsim.toml", {"action.off_band_veh_per_m=0.01"});
  ASSERT_TRUE(l.plan.guard.enabled);
  EXPECT_TRUE(l.plan.guard.site.platoon_locks);
  control::ControlPipeline pipe(l.plan, control::TargetMode::kDesign, {0.0});
  ASSERT_TRUE(pipe.guard().has_value());
  EXPECT_TRUE(pipe.guard()->platoon_locks);
  EXPECT_FALSE(pipe.guard()->positive());
}

TEST(MicrosimConfig, BadKeysNameTheKey) {
  auto error = [](const std::vector<std::string>& sets) {
    try {
      Load("microsim.toml", sets);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(error({"action.off_band_veh_per_m=-1"}), HasSubstr("action.off_band_veh_per_m"));
  EXPECT_THAT(error({"guard.enabled=1"}), HasSubstr("guard.enabled"));
  EXPECT_THAT(error({"action.off_band_veh_per_m=0.01", "analysis.dropped_discharge_veh_per_s=0.5"}),
              HasSubstr("analysis.dropped_discharge_veh_per_s"));
}

}  // namespace
}  // namespace vsl::closed_loop
