// Edie's generalized definitions (src/microsim/edie.h) on hand-made trajectories.
#include "src/microsim/edie.h"

#include <gtest/gtest.h>

#include <cmath>

namespace vsl::microsim {
namespace {

// Feeds a constant-speed trajectory x(t) = x0 + v t in steps of dt over [0, T).
void Drive(EdieGrid* g, double x0, double v, double T, double dt, bool av) {
  for (double t = 0.0; t < T - 1e-9; t += dt) {
    const double x_mid = x0 + v * (t + 0.5 * dt);
    g->Add(t + 0.5 * dt, x_mid, v * dt, dt, av);
  }
}

TEST(EdieTest, TwoVehiclesInOneCell) {
  // One cell of 100 m x 10 s. Vehicle A: 5 m/s from x = 10 (stays inside for 10 s, 50 m);
  // vehicle B (an AV): stopped at x = 80 for the 10 s.
  EdieGrid g(0.0, 100.0, 100.0, 0.0, 10.0, 10.0);
  Drive(&g, 10.0, 5.0, 10.0, 0.5, false);
  Drive(&g, 80.0, 0.0, 10.0, 0.5, true);
  ASSERT_EQ(g.cells_x(), 1u);
  ASSERT_EQ(g.cells_t(), 1u);
  // q = total distance / area = 50 / 1000 veh/s; k = total time / area = 20 / 1000 veh/m.
  EXPECT_NEAR(g.Flow()[0], 0.05, 1e-12);
  EXPECT_NEAR(g.Density()[0], 0.02, 1e-12);
  EXPECT_NEAR(g.Speed()[0], 2.5, 1e-12);  // q / k: space-mean speed
  EXPECT_NEAR(g.AvShare()[0], 0.5, 1e-12);
}

TEST(EdieTest, VehicleCrossingCellsIsSplitByPosition) {
  // 2 cells of 50 m, 1 time bin of 20 s; a vehicle at 10 m/s from x = 0 for 10 s:
  // 50 m and 5 s in each cell.
  EdieGrid g(0.0, 100.0, 50.0, 0.0, 20.0, 20.0);
  Drive(&g, 0.0, 10.0, 10.0, 0.5, false);
  ASSERT_EQ(g.cells_x(), 2u);
  for (std::size_t ix = 0; ix < 2; ++ix) {
    EXPECT_NEAR(g.Distance(0, ix), 50.0, 1e-9);
    EXPECT_NEAR(g.Time(0, ix), 5.0, 1e-9);
    EXPECT_NEAR(g.Flow()[ix], 50.0 / 1000.0, 1e-12);
    EXPECT_NEAR(g.Density()[ix], 5.0 / 1000.0, 1e-12);
    EXPECT_NEAR(g.Speed()[ix], 10.0, 1e-12);
  }
}

TEST(EdieTest, StationaryStreamRecoversQEqualsKv) {
  // A stream at spacing 40 m and speed 20 m/s: k = 1/40, q = k v = 0.5 veh/s, in every
  // cell of 100 m x 60 s once the stream fills the road.
  EdieGrid g(0.0, 1000.0, 100.0, 0.0, 120.0, 60.0);
  for (int i = 0; i < 200; ++i) Drive(&g, -3000.0 + 40.0 * i, 20.0, 120.0, 0.5, i % 10 == 0);
  const auto q = g.Flow(), k = g.Density(), v = g.Speed(), s = g.AvShare();
  for (std::size_t c = 0; c < q.size(); ++c) {
    EXPECT_NEAR(k[c], 1.0 / 40.0, 1e-3) << c;
    EXPECT_NEAR(q[c], 0.5, 0.02) << c;
    EXPECT_NEAR(v[c], 20.0, 1e-9) << c;
    EXPECT_NEAR(s[c], 0.1, 0.03) << c;
  }
}

TEST(EdieTest, EmptyCellsAndShortLastCell) {
  EdieGrid g(0.0, 250.0, 100.0, 0.0, 60.0, 60.0);
  ASSERT_EQ(g.cells_x(), 3u);  // 100, 100, 50
  EXPECT_DOUBLE_EQ(g.CellArea(0, 2), 50.0 * 60.0);
  EXPECT_DOUBLE_EQ(g.XCentres()[2], 225.0);
  g.Add(30.0, 240.0, 10.0, 1.0, false);
  EXPECT_NEAR(g.Flow()[2], 10.0 / 3000.0, 1e-15);
  EXPECT_TRUE(std::isnan(g.Speed()[0]));
  EXPECT_TRUE(std::isnan(g.AvShare()[1]));
  g.Add(30.0, 300.0, 10.0, 1.0, false);  // outside: ignored
  EXPECT_DOUBLE_EQ(g.Time(0, 2), 1.0);
}

}  // namespace
}  // namespace vsl::microsim
