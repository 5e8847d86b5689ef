// PFM2019RAV4 (src/microsim/energy_model.h) at operating points, against its published
// polynomial evaluated term by term here.
#include "src/microsim/energy_model.h"

#include <gtest/gtest.h>

namespace vsl::microsim {
namespace {

TEST(EnergyModelTest, Pfm2019Rav4AtOperatingPoints) {
  // Cruise at 30 m/s: C0 + C1 v + C3 v^3 = 0.14631964767035743 + 0.012179045946260292 * 30
  //   + 2.7432588728174234e-05 * 27000 = 1.251858...
  EXPECT_NEAR(Pfm2019Rav4FuelGramsPerSecond(30.0, 0.0),
              0.14631964767035743 + 0.36537137838780876 + 0.74067989566070432, 1e-14);
  // 10 m/s at +1 m/s^2: + p0 a + p1 a v + p2 a v^2 + q1 a^2 v.
  const double v = 10.0, a = 1.0;
  const double want = 0.14631964767035743 + 0.012179045946260292 * v +
                      2.7432588728174234e-05 * v * v * v + 0.04553801347643801 * a +
                      0.047436831067050676 * a * v + 0.0018022443124799303 * a * v * v +
                      0.02609037187916979 * a * a * v;
  EXPECT_NEAR(Pfm2019Rav4FuelGramsPerSecond(v, a), want, 1e-14);
  // Hard braking at 20 m/s: the polynomial is negative, the floor above vc is 0.
  EXPECT_EQ(Pfm2019Rav4FuelGramsPerSecond(20.0, -3.0), 0.0);
  // Braking at a crawl (v <= vc = 5.98): the idle floor beta0.
  EXPECT_DOUBLE_EQ(Pfm2019Rav4FuelGramsPerSecond(2.0, -3.0), 0.013111753095302022);
  // Standstill: C0 (above beta0).
  EXPECT_DOUBLE_EQ(Pfm2019Rav4FuelGramsPerSecond(0.0, 0.0), 0.14631964767035743);
  // Grade terms: z0 theta + z1 theta v.
  EXPECT_NEAR(
      Pfm2019Rav4FuelGramsPerSecond(30.0, 0.0, 0.01) - Pfm2019Rav4FuelGramsPerSecond(30.0, 0.0),
      0.01 * (1.4940081773441736 + 1.2718495543500672 * 30.0), 1e-13);
}

TEST(EnergyModelTest, NamesRoundTrip) {
  EnergyModel m = EnergyModel::kHbefa3;
  ASSERT_TRUE(ParseEnergyModel("pfm2019rav4", &m));
  EXPECT_EQ(m, EnergyModel::kPfm2019Rav4);
  EXPECT_STREQ(EnergyModelName(m), "pfm2019rav4");
  ASSERT_TRUE(ParseEnergyModel("hbefa3", &m));
  EXPECT_STREQ(EnergyModelName(m), "hbefa3");
  EXPECT_FALSE(ParseEnergyModel("PFM", &m));
}

}  // namespace
}  // namespace vsl::microsim
