#include "src/closed_loop/microsim_loop.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "src/control/controller.h"
#include "src/io/config.h"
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
