// The weaving-zone law V_BN(n / L) (src/microsim/zone_law.h) at fixed vehicle counts.
#include "src/microsim/zone_law.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "src/model/input_error.h"

namespace vsl::microsim {
namespace {

ZoneLaw Law() {
  ZoneLaw z;
  z.start_m = 9000.0;
  z.end_m = 9600.0;  // 600 m
  z.speed_limit_mps = 30.0;
  z.onset_density_veh_per_m = 0.0075;  // 4.5 vehicles
  z.full_density_veh_per_m = 0.04;     // 24 vehicles
  z.congested_speed_limit_mps = 8.0;
  return z;
}

TEST(ZoneLawTest, DensityIsCountOverLength) {
  EXPECT_DOUBLE_EQ(Law().Density(12), 0.02);
  EXPECT_DOUBLE_EQ(Law().Density(0), 0.0);
}

TEST(ZoneLawTest, PiecewiseLinearInTheCount) {
  const ZoneLaw z = Law();
  EXPECT_DOUBLE_EQ(z.SpeedLimit(0), 30.0);
  EXPECT_DOUBLE_EQ(z.SpeedLimit(4), 30.0);  // 0.00667 <= onset
  // 12 vehicles: rho = 0.02, 30 + (0.02 - 0.0075) / (0.04 - 0.0075) * (8 - 30).
  EXPECT_NEAR(z.SpeedLimit(12), 30.0 - 0.0125 / 0.0325 * 22.0, 1e-12);
  EXPECT_NEAR(z.SpeedLimit(24), 8.0, 1e-12);  // exactly full
  EXPECT_DOUBLE_EQ(z.SpeedLimit(60), 8.0);
  // Monotone non-increasing in the count.
  for (int n = 0; n < 40; ++n) EXPECT_GE(z.SpeedLimit(n), z.SpeedLimit(n + 1));
}

TEST(ZoneLawTest, SpeedLimitAtIsTheCountLawAtItsDensity) {
  const ZoneLaw z = Law();
  for (int n = 0; n < 40; ++n) EXPECT_DOUBLE_EQ(z.SpeedLimitAt(z.Density(n)), z.SpeedLimit(n));
}

// The one-lane platoon's speed in the zone (zone_law.h PlatoonSpeed), with the calibrated
// one-lane AV law of configs/microsim.toml (s = 7.78 m, T = 1.11 s).
constexpr double kS = 7.78199, kT = 1.1108;

TEST(ZoneLawTest, ACompactPlatoonLocksTheShippedZoneAtItsCongestedLimit) {
  // configs/microsim.toml's law: a platoon at 30 m/s fills the lane at 1 / (s + 30 T) =
  // 0.024 veh/m, above the onset (0.0075); no fixed point lies above 8 m/s.
  const ZoneLaw z = Law();
  EXPECT_DOUBLE_EQ(z.PlatoonSpeed(kS, kT), 8.0);
  for (double v = 8.5; v <= 30.0; v += 0.5) EXPECT_LT(z.SpeedLimitAt(1.0 / (kS + v * kT)), v);
}

TEST(ZoneLawTest, PlatoonSpeedIsTheLargestFixedPointInClosedForm) {
  // A gentler law: full density 0.2 veh/m. On the linear piece v = g - k (1 / (s + v T) -
  // rho_on), k = (g - v_c) / (rho_full - rho_on), i.e. the larger root of
  // T v^2 + (s - T (g + k rho_on)) v + k - (g + k rho_on) s = 0.
  ZoneLaw z = Law();
  z.full_density_veh_per_m = 0.2;
  const double g = 30.0, k = (30.0 - 8.0) / (0.2 - 0.0075), c = g + k * 0.0075;
  const double b = kS - kT * c, cc = k - c * kS;
  const double root = (-b + std::sqrt(b * b - 4.0 * kT * cc)) / (2.0 * kT);
  ASSERT_GT(root, 8.0);
  ASSERT_LT(root, 30.0);
  EXPECT_NEAR(z.PlatoonSpeed(kS, kT), root, 1e-6);
  // An onset above the platoon's density at the limit: the platoon keeps the limit.
  z = Law();
  z.onset_density_veh_per_m = 0.03;
  z.full_density_veh_per_m = 0.05;
  EXPECT_DOUBLE_EQ(z.PlatoonSpeed(kS, kT), 30.0);
  // T = 0: the platoon sits at its jam spacing at every speed (1 / 7.78 > full): locked.
  EXPECT_DOUBLE_EQ(Law().PlatoonSpeed(kS, 0.0), 8.0);
}

TEST(ZoneLawTest, PlatoonSpeedRejectsBadLaws) {
  EXPECT_THROW(Law().PlatoonSpeed(0.0, kT), InputError);
  EXPECT_THROW(Law().PlatoonSpeed(kS, -1.0), InputError);
  EXPECT_THROW(Law().PlatoonSpeed(std::nan(""), kT), InputError);
}

TEST(ZoneLawTest, ValidateNamesTheKey) {
  ZoneLaw z = Law();
  z.full_density_veh_per_m = 0.005;
  try {
    z.Validate("zone");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("zone.full_density_veh_per_m"));
  }
  z = Law();
  z.congested_speed_limit_mps = 31.0;
  EXPECT_THROW(z.Validate(), InputError);
  z = Law();
  z.end_m = z.start_m;
  EXPECT_THROW(z.Validate(), InputError);
}

}  // namespace
}  // namespace vsl::microsim
