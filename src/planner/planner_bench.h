// Synthetic workload for timing one plan update (the goal: < 5 ms for a 15 km corridor at
// 100 m resolution, three lanes, with fusion). Used by bench/planner_bench.cc (Google
// Benchmark) and `vsl bench planner` (BenchPlannerUpdateMs).
#ifndef VSL_SRC_PLANNER_PLANNER_BENCH_H_
#define VSL_SRC_PLANNER_PLANNER_BENCH_H_

#include <memory>
#include <string>
#include <vector>

#include "src/control/control_options.h"
#include "src/control/pipeline.h"
#include "src/planner/tse_io.h"

namespace vsl::planner {

// A persistent queue (6 m/s) from 55% to 65% of the corridor, free flow (28 m/s)
// elsewhere, on INRIX-like segments every 500 m; persistence_updates - 1 history
// snapshots 60 s apart, so the latest update identifies a standing bottleneck; and
// vehicles_per_lane vehicles per lane with pings_per_vehicle pings each (2 s apart, the
// paper's 30 pings per minute) inside the fusion window.
struct BenchInputs {
  std::vector<TseSnapshot> history;
  TseSnapshot latest;
  std::vector<Ping> pings;
  double now = 0.0;
};
BenchInputs MakeBenchInputs(const control::ControlOptions& opts, int vehicles_per_lane = 20,
                            int pings_per_vehicle = 30);
// Shifts every time (latest, pings, now) by dt so the next Update is a new update.
void AdvanceBenchInputs(BenchInputs* in, double dt);

// A pipeline on opts with the synthetic TorchScript policy (policy.h WriteSyntheticPolicy,
// 11 observation points from -2000 m to +500 m), with the history of `in` already fed.
// mode kMpc: the optimal planner instead (no policy).
struct BenchPlanner {
  std::unique_ptr<control::ControlPipeline> pipeline;
  std::shared_ptr<control::BufferPolicy> policy;  // null with kMpc
  void Update(const BenchInputs& in, control::Plan* plan) {
    pipeline->Update(in.latest, in.pings, in.now, policy.get(), plan);
  }
};
BenchPlanner MakeBenchPlanner(const control::ControlOptions& opts, const BenchInputs& in,
                              control::TargetMode mode = control::TargetMode::kDesign);

// Mean wall-clock milliseconds of one ControlPipeline::Update (fusion, smoothing,
// identification, one policy forward, design) on the workload above, for the corridor of
// the config at config_path (its [planner] etc. tables; unknown keys are errors), run
// repeatedly for about `seconds`. The policy runs with one intra-op thread.
double BenchPlannerUpdateMs(const std::string& config_path, double seconds);

// The same workload for either target mode. With kMpc also the QP figures: the solve wall
// time per update (ETA, QP assembly, Ipopt, target; summed over the lanes solved), the
// solves per update (lanes with an identical smoothed profile share one: in this
// workload every lane has the same pings, so 1), the time per solve, the mean Ipopt
// iterations per solve and the status of the last update's first lane.
struct PlannerBenchResult {
  double update_ms = 0.0;
  long updates = 0;
  double mpc_solve_ms_per_update = 0.0;
  double mpc_solves_per_update = 0.0;
  double mpc_solve_ms_per_solve = 0.0;
  double mpc_iterations_per_solve = 0.0;
  std::size_t mpc_steps = 0;  // QP time steps M of the last solve
  std::string mpc_status;     // "" with kDesign
  long mpc_fallbacks = 0;     // lane plans that fell back to the smoothed profile
};
PlannerBenchResult RunPlannerBench(const std::string& config_path, double seconds,
                                   control::TargetMode mode);

// `vsl bench planner`'s report: plan_update_ms= (with kMpc also the mpc_*= lines) and one
// "# planner ..." line naming config_path and the workload.
std::string FormatPlannerBench(const std::string& config_path, control::TargetMode mode,
                               const PlannerBenchResult& r);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_PLANNER_BENCH_H_
