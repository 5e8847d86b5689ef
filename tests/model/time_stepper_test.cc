// Time stepping: CFL step, landing on t_end, boundaries, conservation with a point queue,
// AVs entering and leaving, target-speed profile.
#include "src/model/time_stepper.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "src/model/flux.h"
#include "src/model/moving_bottleneck.h"

namespace vsl::model {
namespace {

RoadSpec PhysicalSpec() {
  RoadSpec s;  // 3 km, 400 cells, rho_max 0.4, 30 m/s: capacity 3 veh/s
  return s;
}

std::vector<double> Wavy(int n, double base, double amp) {
  std::vector<double> r(n);
  for (int j = 0; j < n; ++j) r[j] = base + amp * std::sin(0.05 * j) * std::cos(0.013 * j * j);
  return r;
}

void ExpectBalanced(const RoadModel& m, const RoadData& d, double mass0) {
  const double scale = std::max(1.0, d.cum_inflow_veh + d.cum_outflow_veh + mass0);
  EXPECT_NEAR(d.Mass(m.dx) - mass0, d.cum_inflow_veh - d.cum_outflow_veh, 1e-12 * scale);
  EXPECT_NEAR(d.cum_demand_veh, d.cum_inflow_veh + d.queue_veh, 1e-12 * scale);
  EXPECT_GE(d.queue_veh, -1e-12 * scale);
}

TEST(TimeStepperTest, StableDtIsCflOverMaxGamma) {
  RoadSpec s = PhysicalSpec();
  s.zones = {{100, 200, 40.0, false, {}}};
  const RoadModel m = BuildRoadModel(s);
  const RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.1));
  EXPECT_DOUBLE_EQ(StableDt(m, d), 0.9 * 7.5 / 40.0);
}

TEST(TimeStepperTest, AdvanceToLandsExactly) {
  const RoadModel m = BuildRoadModel(PhysicalSpec());
  RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.1));
  Workspace ws;
  AdvanceTo(m, d, 1.0, ws);
  EXPECT_EQ(d.t, 1.0);
  AdvanceTo(m, d, 12.345, ws);
  EXPECT_EQ(d.t, 12.345);
  const int64_t steps = d.steps;
  AdvanceTo(m, d, 12.345, ws);  // already there: no step
  EXPECT_EQ(d.steps, steps);
  const double dt = 0.9 * 7.5 / 30.0;  // each call shortens only its own last step
  EXPECT_EQ(steps, static_cast<int64_t>(std::ceil(1.0 / dt) + std::ceil(11.345 / dt)));
}

TEST(TimeStepperTest, UniformStateIsStationaryWithFreeBoundaries) {
  const RoadModel m = BuildRoadModel(PhysicalSpec());
  RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.3));
  Workspace ws;
  AdvanceTo(m, d, 30.0, ws);
  for (double r : d.rho) EXPECT_DOUBLE_EQ(r, 0.3);
  // Counters: throughput f(0.3) = 30 * 0.3 * 0.25 = 2.25 veh/s.
  EXPECT_NEAR(d.cum_outflow_veh, 2.25 * 30.0, 1e-9);
  EXPECT_NEAR(d.total_travel_time_veh_s, 0.3 * 3000.0 * 30.0, 1e-6);
  EXPECT_NEAR(d.total_distance_veh_m, 2.25 * 3000.0 * 30.0, 1e-6);
}

TEST(TimeStepperTest, OpenDownstreamTakesFullDemand) {
  RoadSpec s = PhysicalSpec();
  s.downstream = DownstreamBoundary::kOpen;
  const RoadModel m = BuildRoadModel(s);
  RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.35));
  Workspace ws;
  const double dt = StableDt(m, d);
  Step(m, d, dt, ws);
  EXPECT_DOUBLE_EQ(ws.face_flux[m.cells], Demand(30.0, 0.4, 0.35));  // = capacity 3
  EXPECT_DOUBLE_EQ(d.cum_outflow_veh, 3.0 * dt);
}

TEST(TimeStepperTest, InflowQueueBuildsAndVehiclesAreConserved) {
  RoadSpec s = PhysicalSpec();
  s.upstream = UpstreamBoundary::kInflow;
  s.downstream = DownstreamBoundary::kOpen;
  s.zones = {{2000, 2600, 15.0, false, {}}};  // capacity 1.5 veh/s: a queue spills back
  s.probes_m = {2600};
  const RoadModel m = BuildRoadModel(s);
  RoadData d = InitRoadData(m, Wavy(m.cells, 0.1, 0.05));
  d.inflow_veh_per_s = 2.5;
  const double mass0 = d.Mass(m.dx);
  Workspace ws;
  for (double t = 50; t <= 600; t += 50) {
    AdvanceTo(m, d, t, ws);
    ExpectBalanced(m, d, mass0);
  }
  EXPECT_NEAR(d.cum_demand_veh, 2.5 * 600, 1e-9);
  EXPECT_GT(d.queue_veh, 100.0);  // the queue reached the entrance and keeps growing
  // Once the spill-back reaches the entrance, the queue discharges at the bottleneck rate.
  const double q0 = d.queue_veh;
  AdvanceTo(m, d, 700, ws);
  EXPECT_NEAR((d.queue_veh - q0) / 100.0, 2.5 - 1.5, 0.05);
  ExpectBalanced(m, d, mass0);
}

TEST(TimeStepperTest, QueueDrainsWhenDemandDrops) {
  RoadSpec s = PhysicalSpec();
  s.upstream = UpstreamBoundary::kInflow;
  const RoadModel m = BuildRoadModel(s);
  RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.05));
  d.queue_veh = 50.0;
  d.cum_demand_veh = 50.0;  // the queue is demand that already arrived
  d.inflow_veh_per_s = 0.5;
  const double mass0 = d.Mass(m.dx);
  Workspace ws;
  AdvanceTo(m, d, 200, ws);
  EXPECT_NEAR(d.queue_veh, 0.0, 1e-9);
  EXPECT_NEAR(d.cum_inflow_veh, 50.0 + 0.5 * 200, 1e-9);
  ExpectBalanced(m, d, mass0);
}

TEST(TimeStepperTest, AvsEnterAndLeaveWithoutLoss) {
  RoadSpec s = PhysicalSpec();
  s.upstream = UpstreamBoundary::kInflow;
  s.downstream = DownstreamBoundary::kOpen;
  const RoadModel m = BuildRoadModel(s);
  RoadData d = InitRoadData(m, Wavy(m.cells, 0.08, 0.04));
  d.inflow_veh_per_s = 2.0;
  const double mass0 = d.Mass(m.dx);
  Workspace ws;
  int entered = 0;
  for (int k = 1; k <= 40; ++k) {
    AvState av;
    av.position_m = 0.0;
    av.max_speed_mps = 8.0 + (k % 5) * 3.0;
    av.alpha = 0.5 + 0.01 * k;
    av.id = k;
    d.avs.push_back(av);
    ++entered;
    AdvanceTo(m, d, 15.0 * k, ws);
    ExpectBalanced(m, d, mass0);
  }
  AdvanceTo(m, d, 1200.0, ws);
  ExpectBalanced(m, d, mass0);
  ASSERT_EQ(static_cast<int>(d.avs.size()), entered);
  int left = 0;
  for (const AvState& av : d.avs) {
    EXPECT_GT(av.position_m, 0.0);
    if (!av.on_road) {
      ++left;
      EXPECT_GE(av.position_m, m.length_m);
    } else {
      EXPECT_LT(av.position_m, m.length_m);
    }
  }
  EXPECT_EQ(left, entered);  // even the slowest (8 m/s) crossed 3 km by t = 1200 s
  for (double r : d.rho) {
    EXPECT_GE(r, -1e-12);
    EXPECT_LE(r, m.rho_max + 1e-12);
  }
}

TEST(TimeStepperTest, AvUsesTargetSpeedProfile) {
  const RoadModel m = BuildRoadModel(PhysicalSpec());
  RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.02));
  d.target_speed.assign(m.cells, std::numeric_limits<double>::infinity());
  for (int j = 200; j < m.cells; ++j) d.target_speed[j] = 5.0;
  AvState av;
  av.position_m = 1000.0;
  av.max_speed_mps = 20.0;
  d.avs.push_back(av);
  Workspace ws;
  AdvanceTo(m, d, 10.0, ws);
  EXPECT_NEAR(d.avs[0].position_m, 1200.0, 1e-9);  // 20 m/s below 1500 m
  EXPECT_DOUBLE_EQ(d.avs[0].speed_mps, 20.0);
  AdvanceTo(m, d, 40.0, ws);
  EXPECT_DOUBLE_EQ(d.avs[0].speed_mps, 5.0);  // the profile's 5 m/s beyond 1500 m
  EXPECT_NEAR(d.avs[0].position_m, 1500.0 + 5.0 * (40.0 - 25.0), 20.0 * StableDt(m, d));
}

TEST(TimeStepperTest, TwoAvsInOneCellConserveAndMove) {
  const RoadModel m = BuildRoadModel(PhysicalSpec());
  RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.16));
  for (double v : {9.0, 12.0}) {
    AvState av;
    av.position_m = 1001.0 + v * 0.1;
    av.max_speed_mps = v;
    d.avs.push_back(av);
  }
  const double mass0 = d.Mass(m.dx);
  Workspace ws;
  AdvanceTo(m, d, 60.0, ws);
  ExpectBalanced(m, d, mass0);
  // The faster AV pulls away at its V, the slower one keeps the non-classical shock.
  EXPECT_NEAR(d.avs[0].position_m, 1001.9 + 9.0 * 60.0, 1.0);
  EXPECT_GT(d.avs[1].position_m, d.avs[0].position_m + 100.0);
  EXPECT_NEAR(d.rho[AvCell(m, d.avs[0].position_m) - 3], RhoHat(30, 0.4, 0.6, 9.0), 1e-3);
}

}  // namespace
}  // namespace vsl::model
