// The reason to learn, measured on the shipped scenario (evaluation.h MeasureBaselineGain):
// in configs/default.toml the preventive buffer's rho_b moves bottleneck throughput. Seeds
// 1-4 here; the README's figures use the held-out seeds 1000-1007. The stated amounts are
// below what these seeds measure (printed), and far above the model's noise: the paper-mode
// buffer, which only acts after breakdown, moves throughput by less than 0.5%.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "envs/evaluation.h"
#include "src/model/dynamic_zone.h"
#include "tests/envs/test_config.h"

namespace vsl::envs {
namespace {

TEST(BaselineGain, ThroughputDependsOnRhoBInTheDefaultScenario) {
  const EnvConfig cfg = testing::LoadEnvConfig();
  const BaselineGain g = MeasureBaselineGain(cfg, 7, 4, 1, 0);
  std::printf("%s\n", FormatEvalLine(g.none).c_str());
  double worst = g.sweep.front().throughput_veh_per_h;
  for (const EvalResult& r : g.sweep) {
    std::printf("%s\n", FormatEvalLine(r).c_str());
    worst = std::min(worst, r.throughput_veh_per_h);
  }
  const double best = g.sweep[g.best].throughput_veh_per_h;
  const double spread_pct = 100.0 * (best / worst - 1.0);
  std::printf("best=%s throughput_gain_pct=%.3f spread_pct=%.3f speed_std_change_pct=%.3f\n",
              g.sweep[g.best].controller.c_str(), g.throughput_gain_pct, spread_pct,
              g.speed_std_change_pct);
  // Without control the zone breaks down: throughput stays below the metered capacity.
  const model::ZoneSpec& z = cfg.road.zones[cfg.BottleneckZone()];
  const model::DynamicZoneCapacity cap =
      model::ComputeDynamicZoneCapacity(z.law, z.speed_limit_mps, cfg.road.rho_max_veh_per_m);
  EXPECT_LT(g.none.throughput_veh_per_h, cap.metered_capacity_veh_per_s * 3600.0);
  // The action matters: best and worst constant differ by more than 3%, and the best one
  // beats no control by more than 2%, with a lower speed spread.
  EXPECT_GT(spread_pct, 3.0);
  EXPECT_GT(g.throughput_gain_pct, 2.0);
  EXPECT_LT(g.speed_std_change_pct, -10.0);
}

TEST(BaselineGain, PaperModeBarelyMovesThroughput) {
  const EnvConfig cfg = testing::LoadEnvConfig({"buffer.mode=\"paper\""});
  const BaselineGain g = MeasureBaselineGain(cfg, 4, 4, 1, 0);
  double lo = g.sweep.front().throughput_veh_per_h, hi = lo;
  for (const EvalResult& r : g.sweep) {
    lo = std::min(lo, r.throughput_veh_per_h);
    hi = std::max(hi, r.throughput_veh_per_h);
  }
  std::printf("paper mode: none=%.2f constants in [%.2f, %.2f] veh/h\n",
              g.none.throughput_veh_per_h, lo, hi);
  EXPECT_LT(std::fabs(g.throughput_gain_pct), 1.0);
  EXPECT_LT(100.0 * (hi / lo - 1.0), 1.0);
}

}  // namespace
}  // namespace vsl::envs
