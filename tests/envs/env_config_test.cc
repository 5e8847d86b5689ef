// EnvConfig helpers: exact demand integral, integer ratios, validation error fields.
#include "envs/env_config.h"

#include <gtest/gtest.h>

#include <string>

#include "src/util/input_error.h"
#include "tests/envs/test_config.h"

namespace vsl::envs {
namespace {

TEST(EnvConfig, DemandIntegralIsExactForPiecewiseLinear) {
  DemandOptions d;
  d.times_s = {0.0, 100.0, 300.0};
  d.inflow_veh_per_s = {1.0, 2.0, 0.0};
  ASSERT_NO_THROW(d.Validate());
  EXPECT_DOUBLE_EQ(d.Rate(-10.0), 1.0);
  EXPECT_DOUBLE_EQ(d.Rate(50.0), 1.5);
  EXPECT_DOUBLE_EQ(d.Rate(200.0), 1.0);
  EXPECT_DOUBLE_EQ(d.Rate(400.0), 0.0);
  // Whole profile: 150 + 200 = 350 veh; before the first knot the first value holds.
  EXPECT_DOUBLE_EQ(d.Integral(0.0, 300.0), 350.0);
  EXPECT_DOUBLE_EQ(d.Integral(-100.0, 0.0), 100.0);
  EXPECT_DOUBLE_EQ(d.Integral(50.0, 150.0), 0.5 * (1.5 + 2.0) * 50.0 + 0.5 * (2.0 + 1.5) * 50.0);
  EXPECT_DOUBLE_EQ(d.Integral(0.0, 120.0) + d.Integral(120.0, 300.0), 350.0);
}

TEST(EnvConfig, IntegerRatio) {
  EXPECT_EQ(IntegerRatio(5400.0, 60.0), 90);
  EXPECT_EQ(IntegerRatio(0.0, 60.0), 0);
  EXPECT_EQ(IntegerRatio(90.0, 60.0), -1);
  EXPECT_EQ(IntegerRatio(60.0, 0.0), -1);
  EXPECT_EQ(IntegerRatio(0.3, 0.1), 3);  // round-off tolerant
}

TEST(EnvConfig, ErrorsNameTableAndKey) {
  StepOptions c;
  c.interval_s = -1.0;
  try {
    c.Validate();
    FAIL();
  } catch (const KeyError& e) {
    EXPECT_EQ(e.key(), "control.interval_s");
    EXPECT_NE(std::string(e.what()).find("control.interval_s"), std::string::npos);
  }
  AvOptions a;
  a.penetration = 2.0;
  EXPECT_THROW(a.Validate(), KeyError);
}

// planner.zone_inputs (issue 27 item 5): the env fills the zone from its own [[road.zone]],
// at severity 1; it needs the pings, and a [zone_inputs] table is the planner's, not the env's.
TEST(EnvConfig, ZoneInputsTakeTheRoadsZoneAndNameTheirErrors) {
  const EnvConfig on = testing::LoadEnvConfig({"planner.zone_inputs=true"});
  const control::ControlOptions p = on.PipelineOptions();
  ASSERT_TRUE(p.zone_inputs.enabled);
  const model::ZoneSpec& z = on.road.zones[on.BottleneckZone()];
  EXPECT_EQ(p.zone_inputs.zone.start_m, z.start_m);
  EXPECT_EQ(p.zone_inputs.zone.end_m, z.end_m);
  EXPECT_EQ(p.zone_inputs.zone.law.congested_speed_limit_mps, z.law.congested_speed_limit_mps);
  auto error = [](const std::vector<std::string>& sets) -> std::string {
    try {
      testing::LoadEnvConfig(sets).Validate();
    } catch (const InputError& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_NE(
      error({"planner.zone_inputs=true", "observation.pings=false"}).find("planner.zone_inputs"),
      std::string::npos);
  EXPECT_NE(error({"planner.zone_inputs=true", "zone_inputs.start_m=8600.0"})
                .find("not allowed in an environment config"),
            std::string::npos);
}

}  // namespace
}  // namespace vsl::envs
