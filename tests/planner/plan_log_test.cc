// `vsl plan`'s log lines, exact text: the planner line (policy / MPC), rows outside the
// corridor, and a one-shot plan's pings, MPC and site lines with and without the guard.
#include "src/planner/plan_log.h"

#include <gtest/gtest.h>

#include <string>

namespace vsl::planner {
namespace {

TEST(PlanLog, PlannerLineOfTheMpc) {
  control::ControlOptions opts;
  EXPECT_EQ(PlannerLogLine(nullptr, opts),
            "vsl plan: planner mpc (Ipopt QP): d_max 300 m, speeds [1, 35] m/s, horizon 15000 "
            "m, time step 5 s\n");
}

TEST(PlanLog, RowsOutsideTheCorridor) {
  control::ControlOptions opts;
  opts.start_m = 0;
  opts.end_m = 2500;
  TseReadResult tse;
  tse.rows = 10;
  EXPECT_EQ(TseReadLog(tse, opts, "t.csv"), "");
  tse.ignored_outside = 3;
  EXPECT_EQ(TseReadLog(tse, opts, "t.csv"),
            "vsl plan: t.csv: ignored 3 of 10 rows outside the corridor [0, 2500]\n");
}

TEST(PlanLog, OneShotLines) {
  OneShotResult shot;
  shot.tse.snapshots.resize(2);
  shot.latency_ms = 1.5;
  control::Plan& plan = shot.plan;
  plan.grid_x = {0, 100, 200};
  plan.policy_queries = 1;
  plan.fusion.pings_used = 4;
  plan.fusion.vehicles = 2;
  control::LanePlan lane;
  lane.lane_num = 1;
  control::Site site;
  site.known = true;
  site.x_m = 1200;
  site.rho_b_veh_per_m = 0.15;
  site.design.status = design::DesignStatus::kConverged;
  site.design.buffer_start_m = 700;
  site.design.x_bn_m = 1200;
  site.design.decel_start_m = 400;
  lane.sites = {site};
  control::LanePlan mpc_lane;
  mpc_lane.lane_num = 2;
  mpc_lane.mpc = control::MpcReport{};
  mpc_lane.mpc->message = "solved";
  mpc_lane.mpc->solve_ms = 2.0;
  plan.lanes = {lane, mpc_lane};
  const std::string site_line =
      "vsl plan: lane 1: known bottleneck at 1200.0 m, rho_b 0.15 veh/m, converged, buffer "
      "[700.0, 1200.0] m, deceleration from 400.0 m";
  const std::string tail =
      "vsl plan: lane 2: mpc solved (2.000 ms)\n"
      "vsl plan: wrote o.json (2 snapshots, 2 lanes x 3 points) policy_queries=1 "
      "latency_ms=1.500\n";
  EXPECT_EQ(OneShotLog(shot, "", "o.json"), site_line + "\n" + tail);
  plan.guard = design::SiteBound{};
  plan.guard->rate_gain_veh_per_s = -0.25;
  plan.guard->platoon_locks = true;
  plan.lanes[0].sites[0].guard_open = false;
  EXPECT_EQ(OneShotLog(shot, "v.csv", "o.json"),
            "vsl plan: pings: 4 used (2 vehicles), ignored 0 outside the window, 0 outside the "
            "corridor, 0 on unknown lanes\n" +
                site_line + ", guard_open=0 (rate bound -0.25 veh/s, platoon lock)\n" + tail);
}

}  // namespace
}  // namespace vsl::planner
