#include "src/control/zone_estimate.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "src/model/dynamic_zone.h"
#include "src/util/input_error.h"

namespace vsl::control {
namespace {

using ::testing::HasSubstr;

// configs/default.toml's weaving zone: 30 m/s, 30 -> 18 m/s between 0.03 and 0.16 veh/m.
ZoneInputOptions DefaultZone() {
  ZoneInputOptions o;
  o.enabled = true;
  o.zone.start_m = 8600.0;
  o.zone.end_m = 9200.0;
  o.zone.speed_limit_mps = 30.0;
  o.zone.dynamic = true;
  o.zone.law.onset_density_veh_per_m = 0.03;
  o.zone.law.full_density_veh_per_m = 0.16;
  o.zone.law.congested_speed_limit_mps = 18.0;
  return o;
}
constexpr double kRhoMax = 0.32;

// The speed an AV drives at density k on a day of severity s (the model's Greenshields
// speed under the zone's limit, src/model/dynamic_zone.h).
double DaySpeed(const ZoneInputOptions& o, double s, double k) {
  const model::DynamicZoneLaw day = model::ScaleZoneDrop(o.zone.law, o.zone.speed_limit_mps, s);
  return model::DynamicZoneSpeed(day, o.zone.speed_limit_mps, k) * (1.0 - k / kRhoMax);
}

TEST(ZoneEstimate, RecoversAKnownSeverityOnASyntheticZone) {
  const ZoneInputOptions o = DefaultZone();
  const ZoneEstimator est(o, kRhoMax);
  for (double s : {0.9, 1.0, 1.07, 1.1}) {
    ZoneSums sums;
    for (double k : {0.035, 0.05, 0.08, 0.11, 0.15, 0.2}) est.Add(DaySpeed(o, s, k), k, &sums);
    EXPECT_EQ(sums.pings, 6.0);
    EXPECT_NEAR(est.Severity(sums), s, 1e-12) << s;
  }
  // Its capacity is the zone's at that severity: exact at the table's points, linear between.
  const double at1 =
      model::ComputeDynamicZoneCapacity(o.zone.law, 30.0, kRhoMax).metered_capacity_veh_per_s;
  EXPECT_EQ(est.Capacity(1.0), at1);
  EXPECT_NEAR(at1, 1.633, 1e-3);  // configs/default.toml's metered capacity
  const double at11 =
      model::ComputeDynamicZoneCapacity(model::ScaleZoneDrop(o.zone.law, 30.0, 1.1), 30.0, kRhoMax)
          .metered_capacity_veh_per_s;
  EXPECT_NEAR(est.Capacity(1.1), at11, 2e-4);
  EXPECT_GT(est.Capacity(0.9), est.Capacity(1.0));  // a milder day carries more
  EXPECT_GT(est.Capacity(1.0), est.Capacity(1.1));
}

TEST(ZoneEstimate, FallsBackToTheCalibratedLawWithoutInformativePings) {
  const ZoneInputOptions o = DefaultZone();
  const ZoneEstimator est(o, kRhoMax);
  ZoneSums none;
  EXPECT_EQ(est.Severity(none), 1.0);
  // Below the onset the law is flat (z = 0): whatever the speed, nothing is learnt.
  ZoneSums flat;
  est.Add(20.0, 0.02, &flat);
  est.Add(29.0, 0.01, &flat);
  EXPECT_EQ(flat.zz, 0.0);
  EXPECT_EQ(est.Severity(flat), 1.0);
  // A density at or above jam (no Greenshields speed) is skipped.
  ZoneSums jam;
  est.Add(1.0, kRhoMax, &jam);
  EXPECT_EQ(jam.pings, 0.0);
  // Absurd readings are clamped to [0, kMaxSeverity].
  ZoneSums fast, slow;
  est.Add(40.0, 0.1, &fast);
  est.Add(0.0, 0.1, &slow);
  EXPECT_EQ(est.Severity(fast), 0.0);
  EXPECT_EQ(est.Severity(slow), kMaxSeverity);
  EXPECT_TRUE(est.Inside(8600.0) && est.Inside(9200.0) && !est.Inside(9200.5));
}

TEST(ZoneEstimate, BadOptionsNameTheKey) {
  ZoneInputOptions o = DefaultZone();
  o.zone.end_m = 8000.0;
  try {
    o.Validate();
    FAIL() << "no error";
  } catch (const KeyError& e) {
    EXPECT_THAT(e.what(), HasSubstr("zone_inputs.end_m"));
  }
  o = DefaultZone();
  o.zone.law.congested_speed_limit_mps = 31.0;
  EXPECT_THROW(o.Validate(), KeyError);
  o = DefaultZone();
  o.zone.dynamic = false;
  EXPECT_THROW(o.Validate(), KeyError);
  o.enabled = false;  // off: nothing to check
  EXPECT_NO_THROW(o.Validate());
}

}  // namespace
}  // namespace vsl::control
