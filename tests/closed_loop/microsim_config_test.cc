// The shared tables of a microsim config (issue 26): the guard of `vsl microsim` gets the
// site parameters `vsl analyze` states, through the same builder and the same function.
#include "src/closed_loop/microsim_config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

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

TEST(MicrosimConfig, ShippedConfigsHaveNoGuard) {
  for (const char* name : {"microsim.toml", "microsim_4lane.toml"}) {
    const Loaded l = Load(name, {});
    EXPECT_EQ(l.action.off_band_veh_per_m, 0.0);
    EXPECT_FALSE(l.plan.guard.enabled) << name;
    control::ControlPipeline pipe(l.plan, control::TargetMode::kDesign, {0.0});
    EXPECT_FALSE(pipe.guard().has_value());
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
