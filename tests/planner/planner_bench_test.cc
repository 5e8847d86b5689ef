// `vsl bench planner`'s report lines, exact text, for the design and the MPC (the workload
// itself runs in tests/tools/bench_cli_test.cc).
#include "src/planner/planner_bench.h"

#include <gtest/gtest.h>

#include <string>

namespace vsl::planner {
namespace {

TEST(PlannerBench, FormatsTheDesignAndTheMpcReports) {
  PlannerBenchResult r;
  r.update_ms = 0.25;
  EXPECT_EQ(FormatPlannerBench("p.toml", control::TargetMode::kDesign, r),
            "plan_update_ms=0.25\n"
            "# planner: one update (15 km, 100 m grid, 3 lanes, fusion): 0.250 ms\n");
  r.updates = 40;
  r.mpc_solve_ms_per_update = 0.125;
  r.mpc_solves_per_update = 1;
  r.mpc_solve_ms_per_solve = 0.125;
  r.mpc_iterations_per_solve = 12;
  r.mpc_steps = 30;
  r.mpc_status = "solved";
  EXPECT_EQ(FormatPlannerBench("p.toml", control::TargetMode::kMpc, r),
            "plan_update_ms=0.25\n"
            "mpc_solve_ms_per_update=0.125\n"
            "mpc_solves_per_update=1\n"
            "mpc_solve_ms_per_solve=0.125\n"
            "mpc_iterations_per_solve=12\n"
            "mpc_steps=30\n"
            "mpc_status=solved\n"
            "mpc_fallbacks=0\n"
            "# planner (mpc): p.toml, 40 updates (15 km, 3 lanes, fusion): 0.250 ms per update, "
            "of which QP solve 0.125 ms (1 solves of 0.125 ms, 12 Ipopt iterations, 30 time "
            "steps; lanes with the same smoothed profile share one)\n");
}

}  // namespace
}  // namespace vsl::planner
