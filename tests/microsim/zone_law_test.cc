// The weaving-zone law V_BN(n / L) (src/microsim/zone_law.h) at fixed vehicle counts.
#include "src/microsim/zone_law.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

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
