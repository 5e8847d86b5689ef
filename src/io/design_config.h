// The [buffer] keys of the target design (src/design/buffer_design.h DesignOptions), read
// the same way by the RL environment (envs/env_factory.cc) and the runtime planner
// (src/planner/planner_options.cc), so that `vsl train`, `vsl evaluate` and `vsl plan` share
// one buffer design and one set of key names. Keys and meanings: configs/default.toml and
// configs/planner.toml.
#ifndef VSL_SRC_IO_DESIGN_CONFIG_H_
#define VSL_SRC_IO_DESIGN_CONFIG_H_

#include "src/design/buffer_design.h"
#include "src/io/config.h"
#include "src/planner/mpc_planner.h"

namespace vsl::io {

// mode ("paper" | "preventive"), queue_density_veh_per_m, decel_mps2, max_buffer_length_m,
// min_target_speed_mps, solver_tolerance_m, metered_capacity_veh_per_s, release_margin,
// min_excess_veh, hold_time_s, lookahead_m. Missing keys keep d's values; range
// checks stay in DesignOptions::Validate (the callers add file and line).
void ParseDesignKeys(const ConfigTable& buffer, design::DesignOptions* d);

// The [mpc] keys of the optimal planner (src/planner/mpc_planner.h MpcOptions), shared by
// `vsl plan --planner mpc` and `vsl evaluate --baseline mpc`: d_max_m, v_min_mps,
// v_max_mps, horizon_m, time_step_s, eta_min_speed_mps, max_iterations, tolerance.
// Range errors name the key and its line (MpcOptions::FirstViolation).
void ParseMpcKeys(const ConfigTable& mpc, planner::MpcOptions* o);

}  // namespace vsl::io

#endif  // VSL_SRC_IO_DESIGN_CONFIG_H_
