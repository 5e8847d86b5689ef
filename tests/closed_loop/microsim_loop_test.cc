#include "src/closed_loop/microsim_loop.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "src/control/controller.h"
#include "src/io/config.h"
#include "src/microsim/microsim.h"
#include "src/util/input_error.h"

namespace vsl::closed_loop {
namespace {

using ::testing::HasSubstr;

LoopSetup Shipped() {
  io::Config c = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/microsim.toml");
  LoopSetup s;
  s.sim = microsim::ParseMicrosimOptions(c);
  s.plan = control::ParseControlOptions(c);
  return s;
}

// SUMO's AV ids become keys where they enter the pipeline; two with one key are refused
// (the pair is from tests/control/tse_test.cc), one id seen again is the same vehicle.
TEST(MicrosimLoop, AppendPingsKeysTheIdsAndRefusesTwoWithOneKey) {
  control::VehicleKeyRegistry keys;
  std::vector<control::Ping> out;
  microsim::AvPing a;
  a.vehicle_id = "99p9QqIXitC";
  a.time_s = 30.0;
  a.position_m = 1200.0;
  a.speed_mps = 21.0;
  microsim::AvPing b = a;
  b.vehicle_id = "okgYGiCJRFG";
  AppendPings({a, a}, 3, &keys, &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].vehicle_id, control::VehicleKey("99p9QqIXitC"));
  EXPECT_EQ(out[1].lane, 3);
  EXPECT_DOUBLE_EQ(out[1].position_m, 1200.0);
  EXPECT_DOUBLE_EQ(out[1].speed_mps, 21.0);
  EXPECT_TRUE(std::isnan(out[1].gap_m));
  try {
    AppendPings({b}, 3, &keys, &out);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("microsim AV ids '99p9QqIXitC' and 'okgYGiCJRFG' have the "
                                    "same 64-bit key"));
  }
}

TEST(MicrosimLoop, ShippedSetupIsValidAndChecksItsCorridor) {
  LoopSetup s = Shipped();
  s.Validate("microsim.toml");
  s.plan.end_m = s.sim.length_m + 100.0;
  try {
    s.Validate("microsim.toml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("microsim.toml: key 'planner.end_m'"));
  }
  s = Shipped();
  s.sim.observation.latency_s = s.plan.max_snapshot_age_s + 60.0;
  EXPECT_THROW(s.Validate("m"), InputError);
}

TEST(MicrosimLoop, ConstantsAndPoliciesAreScaledToOneLane) {
  const LoopSetup s = Shipped();
  EXPECT_EQ(PolicyFor(s, control::ParseController("none", "c"), nullptr), nullptr);
  EXPECT_EQ(PolicyFor(s, control::ParseController("mpc", "c"), nullptr), nullptr);
  auto c = PolicyFor(s, control::ParseController("constant:0.2", "c"), nullptr);
  ASSERT_NE(c, nullptr);
  double rho = 0.0;
  const float obs = 20.0f;
  c->Query(&obs, 1, &rho);
  EXPECT_DOUBLE_EQ(rho, 0.2 / s.lane_scale);
  EXPECT_THROW(PolicyFor(s, control::ParseController("policy", "c"), nullptr), InputError);
}

}  // namespace
}  // namespace vsl::closed_loop
