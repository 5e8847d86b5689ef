// Dynamic bottleneck zone: the law, its metered capacity and the capacity drop when the
// zone is overloaded (DESIGN.md section 3).
#include "src/model/dynamic_zone.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <vector>

#include "src/model/flux.h"
#include "src/model/time_stepper.h"

namespace vsl::model {
namespace {

const DynamicZoneLaw kLaw{0.05, 0.25, 10.0, {}, {}};

TEST(DynamicZoneTest, LawIsPiecewiseLinear) {
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.0), 30);
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.05), 30);
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.15), 20);
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.25), 10);
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.4), 10);
}

TEST(DynamicZoneTest, TabulatedLawIsExactAtItsPointsAndLinearBetween) {
  DynamicZoneLaw t;
  t.table_density_veh_per_m = {0.0, 0.1, 0.3};
  t.table_speed_mps = {20.0, 12.0, 4.0};
  ASSERT_TRUE(t.tabulated());
  // The zone's own limit plays no part in a table.
  for (double limit : {30.0, 20.0}) {
    EXPECT_EQ(DynamicZoneSpeed(t, limit, 0.0), 20.0);
    EXPECT_EQ(DynamicZoneSpeed(t, limit, 0.1), 12.0);
    EXPECT_EQ(DynamicZoneSpeed(t, limit, 0.3), 4.0);
    EXPECT_DOUBLE_EQ(DynamicZoneSpeed(t, limit, 0.05), 16.0);
    EXPECT_DOUBLE_EQ(DynamicZoneSpeed(t, limit, 0.2), 8.0);
    EXPECT_DOUBLE_EQ(DynamicZoneSpeed(t, limit, 0.25), 6.0);
    EXPECT_EQ(DynamicZoneSpeed(t, limit, 0.4), 4.0);    // flat beyond the last point
    EXPECT_EQ(DynamicZoneSpeed(t, limit, -1.0), 20.0);  // and before the first
  }
  EXPECT_EQ(DynamicZoneMinSpeed(t), 4.0);
  // Severity scales each point's drop below the limit; 1 leaves the table untouched.
  const DynamicZoneLaw s = ScaleZoneDrop(t, 30.0, 0.5);
  EXPECT_EQ(s.table_speed_mps, (std::vector<double>{25.0, 21.0, 17.0}));
  EXPECT_EQ(ScaleZoneDrop(t, 30.0, 1.0).table_speed_mps, t.table_speed_mps);
  // The piecewise-linear law keeps its formula, bit for bit.
  EXPECT_EQ(ScaleZoneDrop(kLaw, 30.0, 1.1).congested_speed_limit_mps, 30.0 - 1.1 * (30.0 - 10.0));
  EXPECT_EQ(DynamicZoneMinSpeed(kLaw), 10.0);
  // Its capacity: the scan's maximum of gamma_z(rho) rho (1 - rho / rho_max).
  const DynamicZoneCapacity c = ComputeDynamicZoneCapacity(t, 30.0, 0.6);
  double best = 0;
  for (int i = 0; i <= 600000; ++i) {
    const double x = 0.6 * i / 600000;
    best = std::max(best, DynamicZoneSpeed(t, 30, x) * x * (1 - x / 0.6));
  }
  EXPECT_NEAR(c.metered_capacity_veh_per_s, best, 1e-9);
  EXPECT_DOUBLE_EQ(c.overloaded_discharge_veh_per_s, 4.0 * 0.15);
}

TEST(DynamicZoneTest, ZoneAtAGivenDensityGetsTheTablesSpeed) {
  // A 1 km road at a uniform 0.15 veh/m with a tabulated zone on [400, 600] m: after one
  // step the zone's cells carry the table's speed at 0.15 (12 - 0.05 / 0.2 x 8 = 10 m/s).
  RoadSpec spec;
  spec.length_m = 1000.0;
  spec.cells = 10;
  spec.rho_max_veh_per_m = 0.6;
  spec.speed_limit_mps = 30.0;
  ZoneSpec z;
  z.start_m = 400.0;
  z.end_m = 600.0;
  z.speed_limit_mps = 30.0;
  z.dynamic = true;
  z.law.table_density_veh_per_m = {0.0, 0.1, 0.3};
  z.law.table_speed_mps = {20.0, 12.0, 4.0};
  spec.zones = {z};
  const RoadModel m = BuildRoadModel(spec);
  RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.15));
  ApplyDynamicZones(m, d);
  for (int j = 0; j < m.cells; ++j)
    EXPECT_DOUBLE_EQ(d.gamma[j], j == 4 || j == 5 ? 10.0 : 30.0) << "cell " << j;
}

TEST(DynamicZoneTest, CapacityAndDischarge) {
  const DynamicZoneCapacity c = ComputeDynamicZoneCapacity(kLaw, 30, 0.4);
  // gamma_z(0.2) = 15: overloaded discharge 15 * 0.1 = 1.5 veh/s.
  EXPECT_DOUBLE_EQ(c.overloaded_discharge_veh_per_s, 1.5);
  double best = 0;
  for (int i = 0; i <= 400000; ++i) {
    const double x = 0.4 * i / 400000;
    best = std::max(best, DynamicZoneSpeed(kLaw, 30, x) * x * (1 - x / 0.4));
  }
  EXPECT_NEAR(c.metered_capacity_veh_per_s, best, 1e-9);
  EXPECT_GE(c.metered_capacity_veh_per_s, best);
  EXPECT_GT(c.metered_capacity_veh_per_s, c.overloaded_discharge_veh_per_s);
  EXPECT_LT(c.metered_density_veh_per_m, CriticalDensity(0.4));
}

// A 3 km road, the dynamic zone on [2000, 2600] m, inflow q_in; returns the discharge
// measured at the zone's end over [t0, t1].
double ZoneDischarge(double q_in, double t0, double t1, double* zone_mean) {
  RoadSpec s;
  s.upstream = UpstreamBoundary::kInflow;
  s.downstream = DownstreamBoundary::kOpen;
  ZoneSpec z;
  z.start_m = 2000;
  z.end_m = 2600;
  z.speed_limit_mps = 30;
  z.dynamic = true;
  z.law = kLaw;
  s.zones = {z};
  s.probes_m = {2600};
  const RoadModel m = BuildRoadModel(s);
  RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.0));
  d.inflow_veh_per_s = q_in;
  const double mass0 = d.Mass(m.dx);
  Workspace ws;
  AdvanceTo(m, d, t0, ws);
  const double c0 = d.cum_probe_veh[0];
  AdvanceTo(m, d, t1, ws);
  EXPECT_NEAR(d.Mass(m.dx) - mass0, d.cum_inflow_veh - d.cum_outflow_veh, 1e-9);
  const auto& zc = m.dynamic_zones[0];
  double sum = 0;
  for (int j = zc.first_cell; j < zc.last_cell; ++j) sum += d.rho[j];
  *zone_mean = sum / (zc.last_cell - zc.first_cell);
  return (d.cum_probe_veh[0] - c0) / (t1 - t0);
}

TEST(DynamicZoneTest, OverloadedZoneDropsCapacity) {
  const DynamicZoneCapacity c = ComputeDynamicZoneCapacity(kLaw, 30, 0.4);
  double mean = 0;
  const double q = ZoneDischarge(2.5, 900, 1200, &mean);
  std::printf("overloaded: discharge %.4f (drop %.4f, capacity %.4f), zone mean %.4f\n", q,
              c.overloaded_discharge_veh_per_s, c.metered_capacity_veh_per_s, mean);
  // The zone creeps up to the critical density (the transonic state is approached
  // algebraically slowly), so the discharge approaches the drop from above.
  EXPECT_GE(q, c.overloaded_discharge_veh_per_s);
  EXPECT_LT(q, 1.04 * c.overloaded_discharge_veh_per_s);
  EXPECT_LT(q, 0.85 * c.metered_capacity_veh_per_s);
  EXPECT_NEAR(mean, CriticalDensity(0.4), 0.01);
}

TEST(DynamicZoneTest, MeteredInflowKeepsCapacity) {
  const DynamicZoneCapacity c = ComputeDynamicZoneCapacity(kLaw, 30, 0.4);
  const double q_in = 0.98 * c.metered_capacity_veh_per_s;
  double mean = 0;
  const double q = ZoneDischarge(q_in, 600, 900, &mean);
  std::printf("metered: discharge %.4f of inflow %.4f, zone mean %.4f\n", q, q_in, mean);
  EXPECT_NEAR(q, q_in, 1e-3);
  EXPECT_GT(q, c.overloaded_discharge_veh_per_s + 0.3);
  EXPECT_LT(mean, c.metered_density_veh_per_m + 1e-9);
}

}  // namespace
}  // namespace vsl::model
