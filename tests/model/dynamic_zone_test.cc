// Dynamic bottleneck zone: the law, its metered capacity and the capacity drop when the
// zone is overloaded (DESIGN.md section 3).
#include "src/model/dynamic_zone.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "src/model/flux.h"
#include "src/model/time_stepper.h"

namespace vsl::model {
namespace {

const DynamicZoneLaw kLaw{0.05, 0.25, 10.0};

TEST(DynamicZoneTest, LawIsPiecewiseLinear) {
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.0), 30);
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.05), 30);
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.15), 20);
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.25), 10);
  EXPECT_DOUBLE_EQ(DynamicZoneSpeed(kLaw, 30, 0.4), 10);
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
