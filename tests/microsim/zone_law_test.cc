// The weaving-zone law V_BN(n / L) (src/microsim/zone_law.h) at fixed vehicle counts.
#include "src/microsim/zone_law.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "src/util/input_error.h"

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

// The authors' law (zone_law.h "idm_equilibrium") with their IDM and c = 0.6.
ZoneLaw Authors() {
  ZoneLaw z = Law();
  z.kind = ZoneLawKind::kIdmEquilibrium;
  z.speed_limit_mps = 33.0;
  z.coefficient = 0.6;
  z.forced_decel_mps2 = 1.0;
  z.idm = IdmEquilibrium{33.0, 1.0, 2.0, 4.0, 4.0};
  return z;
}

TEST(ZoneLawTest, IdmEquilibriumLawIsCTimesTheInverseEquilibrium) {
  const ZoneLaw z = Authors();
  for (int n = 1; n < 100; n += 7) {
    const double k = n / 600.0;
    EXPECT_DOUBLE_EQ(z.SpeedLimit(n), 0.6 * z.idm.SpeedAt(k));
    // The humans' equilibrium at V_BN / c is the zone's density.
    if (k < z.idm.JamDensity()) {
      EXPECT_NEAR(z.idm.DensityAt(z.SpeedLimit(n) / 0.6), k, 1e-13);
    }
  }
  EXPECT_DOUBLE_EQ(z.SpeedLimit(0), 0.6 * 33.0);
  EXPECT_DOUBLE_EQ(z.SpeedLimit(100), 0.0);  // 100 / 600 m = the jam density 1 / (s0 + l)
  EXPECT_TRUE(z.PerVehicle());
  EXPECT_FALSE(Law().PerVehicle());
}

TEST(ZoneLawTest, FluxPeakMatchesADenseScanAndThePapersThroughputs) {
  const ZoneLaw z = Authors();
  const ZoneFluxPeak p = z.FluxPeak();
  // An independent scan at 1e-7 veh/m over [0.02, 0.06] (a coarse look at 1e-3 over the
  // whole range puts the maximum there).
  double best = 0.0, at = 0.0;
  for (double k = 1e-3; k < 1.0 / 6.0; k += 1e-3)
    EXPECT_LE(k * 0.6 * z.idm.SpeedAt(k), p.flux_veh_per_s + 1e-12);
  for (double k = 0.02; k < 0.06; k += 1e-7) {
    const double q = k * 0.6 * z.idm.SpeedAt(k);
    if (q > best) {
      best = q;
      at = k;
    }
  }
  EXPECT_NEAR(p.flux_veh_per_s, best, 1e-9);
  EXPECT_NEAR(p.density_veh_per_m, at, 2e-6);
  EXPECT_GE(p.flux_veh_per_s, best - 1e-12);
  // The note's figures: a peak of about 1563 veh/h near 37 veh/km; 1486 veh/h at 50 veh/km.
  EXPECT_NEAR(3600.0 * p.flux_veh_per_s, 1563.3, 0.5);
  EXPECT_NEAR(1e3 * p.density_veh_per_m, 37.4, 0.2);
  EXPECT_NEAR(3600.0 * z.Flux(0.05), 1485.7, 0.5);
  // Congested: the falling branch.
  EXPECT_FALSE(z.Congested(0.03, p));
  EXPECT_TRUE(z.Congested(0.05, p));
}

TEST(ZoneLawTest, FreeStateHasTheBrakingLagAndACapacityAboveThePeak) {
  const ZoneLaw z = Authors();
  const ZoneFluxPeak peak = z.FluxPeak();
  // Slow arrivals (at or below V): no braking lag, the free state is the static curve.
  ZoneFreeState s;
  ASSERT_TRUE(z.FreeState(0.3, 0.0, peak, &s));
  EXPECT_NEAR(s.vehicles / 600.0 * s.speed_mps, 0.3, 1e-6);  // q = k V
  EXPECT_NEAR(s.speed_mps, z.SpeedLimitAt(s.vehicles / 600.0), 2e-3);
  EXPECT_NEAR(z.FreeCapacity(0.0, peak), z.FluxPeak().flux_veh_per_s, 1e-4);
  // Arrivals at v0 brake (v0^2 - V^2) / (2 b) above V: the zone holds fewer vehicles, so the
  // free state carries more than the static peak (the issue's ~2050-2075 veh/h).
  const double cap = z.FreeCapacity(33.0, peak);
  EXPECT_GT(cap, z.FluxPeak().flux_veh_per_s * 1.2);
  ASSERT_TRUE(z.FreeState(0.9 * cap, 33.0, peak, &s));
  EXPECT_NEAR(s.braking_m, std::min(600.0, (33.0 * 33.0 - s.speed_mps * s.speed_mps) / 2.0), 1e-6);
  EXPECT_NEAR(s.speed_mps, z.SpeedLimitAt(s.vehicles / 600.0), 2e-3);
  EXPECT_FALSE(z.FreeState(1.01 * cap, 33.0, peak, nullptr));
}

TEST(ZoneLawTest, IdmEquilibriumLawValidatesItsKeys) {
  ZoneLaw z = Authors();
  z.coefficient = 0.0;
  EXPECT_THAT([&] { z.Validate("zone"); },
              ::testing::ThrowsMessage<InputError>(::testing::HasSubstr("zone.coefficient")));
  z = Authors();
  z.forced_decel_mps2 = -1.0;
  EXPECT_THAT([&] { z.Validate("zone"); },
              ::testing::ThrowsMessage<InputError>(::testing::HasSubstr("zone.forced_decel_mps2")));
  ZoneLawKind k = ZoneLawKind::kPiecewiseLinear;
  EXPECT_TRUE(ParseZoneLawKind("idm_equilibrium", &k));
  EXPECT_EQ(k, ZoneLawKind::kIdmEquilibrium);
  EXPECT_STREQ(ZoneLawKindName(k), "idm_equilibrium");
  EXPECT_FALSE(ParseZoneLawKind("idm", &k));
}

}  // namespace
}  // namespace vsl::microsim
