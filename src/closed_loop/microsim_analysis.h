// `vsl analyze` of a `vsl microsim` config ([corridor] instead of [road]): the bound of
// envs/corridor_analysis.h in the SUMO corridor's own terms, from what the planner is given
// and what SUMO measured: the planner's FD ([fd]) and AV law ([buffer]), the zone's measured
// capacity ([buffer] metered_capacity_veh_per_s) and dropped discharge ([analysis]
// dropped_discharge_veh_per_s; `vsl calibrate` writes both), the demand of [demand] and
// [ramps], all counted where the microsim counts its throughput: the mainline downstream
// of the zone. With ramps, 1 - ramps.off_share of the metered mainline flow passes there
// and the on-ramp joins unmetered (controllability.h, step 4). It also reports what the
// planner's own design meters (design_*): the design aims the mainline meter at
// (1 - margin) q_cap and knows no ramps. One lane (the car-following law) adds whether a
// platoon locks the zone (zone_platoon_*); the authors' zone law ([zone] law =
// "idm_equilibrium") adds its flux curve, free capacity and buffer bound (zone_*).
#ifndef VSL_SRC_CLOSED_LOOP_MICROSIM_ANALYSIS_H_
#define VSL_SRC_CLOSED_LOOP_MICROSIM_ANALYSIS_H_

#include <string>

#include "src/io/config.h"
#include "src/io/key_value_report.h"

namespace vsl::closed_loop {

// A microsim config: [corridor] and no [road] (the analysis `vsl analyze` picks).
bool IsMicrosimConfig(const io::Config& cfg);

// Reads everything and checks every key before it analyses, so bad input (vsl::InputError)
// reports nothing but the error. config_name is the report's config=.
io::KeyValueReport AnalyzeMicrosimCorridor(const io::Config& cfg, const std::string& config_name,
                                           double speed_step_mps);

}  // namespace vsl::closed_loop

#endif  // VSL_SRC_CLOSED_LOOP_MICROSIM_ANALYSIS_H_
