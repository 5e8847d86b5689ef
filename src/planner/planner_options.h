// Options of the runtime speed planner (paper, Figure "Data pipeline for the Speed
// Planner", steps 2-6) and their TOML schema (configs/planner.toml documents every key).
//
// Tables read by ParsePlannerOptions:
//   [planner]    corridor and input handling: start_m, end_m, grid_step_m, lanes,
//                lane_nums, fusion_cell_m, fusion_window_s, max_snapshot_age_s,
//                max_speed_mps
//   [smoothing]  design::KernelOptions: kernel, window_m, sigma_m
//   [fd]         design::GreenshieldsFd: gamma_mps, rho_max_veh_per_m, or
//                calibration_csv (+ calibration_fit) to fit it by least squares
//   [buffer]     design::DesignOptions (queue threshold, a_d, l_max, floor, gap rule)
//   [bottleneck] design::FrontierOptions (PeMS frontier rule and track classification)
//   [mpc]        MpcOptions of the optimal planner (vsl plan --planner mpc): d_max_m,
//                v_min_mps, v_max_mps, horizon_m, time_step_s, eta_min_speed_mps,
//                max_iterations, tolerance. Read and validated with either planner.
#ifndef VSL_SRC_PLANNER_PLANNER_OPTIONS_H_
#define VSL_SRC_PLANNER_PLANNER_OPTIONS_H_

#include <string>
#include <vector>

#include "src/design/bottleneck_identification.h"
#include "src/design/buffer_design.h"
#include "src/design/kernel_smoothing.h"
#include "src/io/config.h"
#include "src/planner/mpc_planner.h"

namespace vsl::planner {

struct PlannerOptions {
  // Corridor [start_m, end_m] in the direction of travel (postmiles converted to m).
  double start_m = 0.0;
  double end_m = 15000.0;
  // Planner grid: start_m, start_m + step, ..., and end_m itself (the last interval is
  // shorter when the length is not a multiple of the step).
  double grid_step_m = 100.0;
  // Lane labels as the CIRCLES vehicle stack numbers them (lane_num in the plan, lane in
  // the pings). lanes in the config must equal lane_nums.size().
  std::vector<int> lane_nums = {1, 2, 3};
  // Fusion (paper, "Fusion Module"): sub-segment length and the ping window before `now`.
  double fusion_cell_m = 50.0;
  double fusion_window_s = 60.0;
  // Latest snapshot older than this (relative to now) is stale. 0 disables the check.
  double max_snapshot_age_s = 300.0;
  // Speeds above this (m/s) in the TSE or the pings are rejected as absurd.
  double max_speed_mps = 60.0;

  design::KernelOptions smoothing;
  design::DesignOptions design;  // design.fd is the FD of the density estimate
  design::FrontierOptions bottleneck;
  MpcOptions mpc;

  // Throws vsl::InputError naming the key ("planner.grid_step_m ...") and value.
  void Validate() const;
  // The planner grid (see grid_step_m).
  std::vector<double> Grid() const;
  double length_m() const { return end_m - start_m; }
};

// Reads the six tables of root (all optional except [planner]; missing keys keep the
// defaults above), validates, and returns the options. Unknown keys inside these tables
// are left for the caller's Config::CheckAllKeysUsed(). Errors are vsl::InputError naming
// file:line and the dotted key. A relative fd.calibration_csv is resolved against the
// directory of the config file.
PlannerOptions ParsePlannerOptions(const io::Config& config);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_PLANNER_OPTIONS_H_
