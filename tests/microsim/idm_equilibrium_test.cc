// The IDM's homogeneous equilibrium and its inverse (src/microsim/idm_equilibrium.h).
#include "src/microsim/idm_equilibrium.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "src/util/input_error.h"

namespace vsl::microsim {
namespace {

// The paper's authors' IDM (il-traffic bottleneck.py).
IdmEquilibrium Authors() { return IdmEquilibrium{33.0, 1.0, 2.0, 4.0, 4.0}; }

TEST(IdmEquilibriumTest, DensityIsTheTextbookEquilibrium) {
  const IdmEquilibrium e = Authors();
  // v = 20: s_e = (2 + 20) / sqrt(1 - (20/33)^4), k = 1 / (s_e + 4), by hand.
  const double r = 20.0 / 33.0;
  const double s_e = 22.0 / std::sqrt(1.0 - r * r * r * r);
  EXPECT_NEAR(e.DensityAt(20.0), 1.0 / (s_e + 4.0), 1e-15);
  EXPECT_DOUBLE_EQ(e.DensityAt(0.0), 1.0 / 6.0);  // jam: s0 + l
  EXPECT_DOUBLE_EQ(e.DensityAt(33.0), 0.0);
  EXPECT_DOUBLE_EQ(e.JamDensity(), 1.0 / 6.0);
  for (double v = 0.0; v < 32.9; v += 0.1) EXPECT_GT(e.DensityAt(v), e.DensityAt(v + 0.1));
}

TEST(IdmEquilibriumTest, SpeedIsTheExactInverse) {
  const IdmEquilibrium e = Authors();
  // k(v_e(k)) = k over the whole open range, to rounding.
  for (double k = 1e-4; k < e.JamDensity(); k += 1e-3)
    EXPECT_NEAR(e.DensityAt(e.SpeedAt(k)), k, 1e-13 * std::max(1.0, k)) << k;
  // v_e(k(v)) = v.
  for (double v = 0.05; v < 32.99; v += 0.37) EXPECT_NEAR(e.SpeedAt(e.DensityAt(v)), v, 1e-9) << v;
  EXPECT_DOUBLE_EQ(e.SpeedAt(0.0), 33.0);
  EXPECT_DOUBLE_EQ(e.SpeedAt(-1.0), 33.0);
  EXPECT_DOUBLE_EQ(e.SpeedAt(1.0 / 6.0), 0.0);
  EXPECT_DOUBLE_EQ(e.SpeedAt(0.5), 0.0);
}

TEST(IdmEquilibriumTest, ValidateNamesTheKey) {
  IdmEquilibrium e = Authors();
  e.time_headway_s = 0.0;
  EXPECT_THAT(
      [&] { e.Validate("zone.idm"); },
      ::testing::ThrowsMessage<InputError>(::testing::HasSubstr("zone.idm.time_headway_s")));
  e = Authors();
  e.min_gap_m = -1.0;
  EXPECT_THAT([&] { e.Validate("zone.idm"); },
              ::testing::ThrowsMessage<InputError>(::testing::HasSubstr("zone.idm.min_gap_m")));
  e = Authors();
  e.desired_speed_mps = std::nan("");
  EXPECT_THROW(e.Validate("x"), InputError);
}

}  // namespace
}  // namespace vsl::microsim
