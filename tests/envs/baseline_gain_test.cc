// The reason to learn, measured on the shipped scenario: no control vs a sweep of constant
// rho_b (evaluation.h MeasureBaselineGain). The numbers are printed; the assertions state
// what the default scenario shows today (see the envs report): the capacity drop happens
// without control, the controlled runs never lose throughput and they lower the speed
// spread. A clear throughput gain (the paper's +5%) is NOT asserted because the model does
// not show one: with a standing queue at the zone the zone discharges its overloaded rate
// whatever the buffer upstream does, so the episode throughput is nearly invariant.
#include <gtest/gtest.h>

#include <cstdio>

#include "envs/evaluation.h"
#include "src/model/dynamic_zone.h"
#include "tests/envs/test_config.h"

namespace vsl::envs {
namespace {

TEST(BaselineGain, DefaultScenario) {
  const EnvConfig cfg = testing::LoadEnvConfig();
  const BaselineGain g = MeasureBaselineGain(cfg, 5, 8, 1, 0);
  std::printf("%s\n", FormatEvalLine(g.none).c_str());
  for (const EvalResult& r : g.sweep) std::printf("%s\n", FormatEvalLine(r).c_str());
  std::printf("best=%s throughput_gain_pct=%.3f speed_std_change_pct=%.3f\n",
              g.sweep[g.best].controller.c_str(), g.throughput_gain_pct, g.speed_std_change_pct);
  // Without control the zone breaks down: throughput stays below the metered capacity.
  const model::ZoneSpec& z = cfg.road.zones[cfg.BottleneckZone()];
  const model::DynamicZoneCapacity cap =
      model::ComputeDynamicZoneCapacity(z.law, z.speed_limit_mps, cfg.road.rho_max_veh_per_m);
  EXPECT_LT(g.none.throughput_veh_per_h, cap.metered_capacity_veh_per_s * 3600.0);
  EXPECT_GE(g.throughput_gain_pct, 0.0);
  EXPECT_LT(g.speed_std_change_pct, -1.0);
  for (const EvalResult& r : g.sweep) EXPECT_LT(r.travel_time_h, g.none.travel_time_h);
}

}  // namespace
}  // namespace vsl::envs
