// Writers of the planner's outputs:
//   - speed_planner.json in the CIRCLES format (DESIGN.md section 8): a JSON array of
//     records {"position", "lane_num", "target_speed", "max_headway", "published_at"},
//     every value a string, sorted by lane_num (numerically) then position. Positions
//     and speeds are written with one decimal ("1234.0", "24.6"; m and m/s), lane_num
//     and max_headway as integers ("2", "0"), published_at as Unix seconds with one
//     decimal ("1700000000.0").
//   - the stage profile (--out-profile): every stage per lane and grid position plus the
//     bottleneck report, as HDF5 (.h5/.hdf5) or CSV (.csv), chosen by extension.
// Every file is written through util::AtomicOutput: a failure leaves the previous file (if
// any) byte-identical and no temporary behind.
#ifndef VSL_SRC_PLANNER_PLAN_OUTPUT_H_
#define VSL_SRC_PLANNER_PLAN_OUTPUT_H_

#include <string>

#include "src/control/pipeline.h"

namespace vsl::planner {

using control::LanePlan;
using control::Plan;

// The JSON text of the plan (ends with a newline).
std::string PlanToJson(const Plan& plan);

enum class ProfileFormat { kHdf5, kCsv };
// By extension (.h5, .hdf5, .csv; case-insensitive); vsl::InputError naming `what`
// (e.g. "--out-profile") otherwise.
ProfileFormat ProfileFormatFor(const std::string& path, const std::string& what);

// CSV stage profile: '#'-prefixed report lines (one per lane: bottleneck, rho_b, buffer
// and deceleration extents of the primary site; one "# lane N site: ..." line per site;
// with the mpc controller one "# lane N mpc: status=..." line; one per frontier), then the
// header
// lane_num,position_m,raw_mps,fused_mps,smoothed_mps,density_veh_per_m,target_speed_mps,
// max_headway and one row per lane and grid position.
std::string PlanProfileCsv(const Plan& plan);

// HDF5 stage profile, written to `path` directly (callers go through AtomicOutput):
//   /x (grid, m); per lane group /lane_<num>/: raw_mps, fused_mps, smoothed_mps,
//   density_veh_per_m, target_speed_mps, max_headway (datasets over the grid), the
//   attributes lane_num, standing_bottleneck_m (NaN if none), rho_b_veh_per_m (NaN if
//   the policy was not queried), design_status, decel_status, queue_start_m,
//   buffer_start_m, buffer_length_m, buffer_speed_mps, decel_start_m, decel_length_m,
//   planner ("design" or "mpc"; with mpc also mpc_status, mpc_message, mpc_iterations,
//   mpc_objective, mpc_max_delay_m), /lane_<num>/sites/{x_m, known, rho_b_veh_per_m,
//   buffer_length_m} (one entry per site, upstream to downstream),
//   and /lane_<num>/frontiers/{position_m, mean_position_m, speed_mps, age_updates,
//   type} (type: 0 transient, 1 standing, 2 shockwave; attribute "types" names them).
//   Root attributes: vsl_version, config (effective TOML), published_at, tse_time_s, units.
void WritePlanProfileHdf5(const Plan& plan, const std::string& path,
                          const std::string& config_toml);

// Writes the plan JSON to json_path and, when profile_path is not empty, the stage
// profile: both temporaries are written first, then both renamed, so a failure while
// writing leaves both previous files untouched.
void WritePlanOutputs(const Plan& plan, const std::string& json_path,
                      const std::string& profile_path, const std::string& config_toml);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_PLAN_OUTPUT_H_
