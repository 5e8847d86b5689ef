// The controllability bound (src/design/controllability.h) as key=value report fields, the
// lines both analyses of `vsl analyze` print (envs/corridor_analysis.h for the PDE corridor,
// src/closed_loop/microsim_analysis.h for the SUMO one) and the Python module returns.
#ifndef VSL_SRC_CONTROL_CONTROLLABILITY_REPORT_H_
#define VSL_SRC_CONTROL_CONTROLLABILITY_REPORT_H_

#include <vector>

#include "src/control/control_options.h"
#include "src/design/controllability.h"
#include "src/io/key_value_report.h"

namespace vsl::control {

// road_capacity_veh_per_s and the AV law (av_law, alpha or jam_spacing_m, time_headway_s).
void AddMeterLaw(const design::ControllabilityInput& in, double road_capacity,
                 io::KeyValueReport* out);
// min_target_speed_mps ... throughput_gain_bound_pct: the bound and its point-queue episode.
void AddBound(const design::ControllabilityInput& in, const design::ControllabilityReport& r,
              io::KeyValueReport* out);
// controllable=0|1 and, when 0, reason=.
void AddVerdict(const design::ControllabilityReport& r, io::KeyValueReport* out);
// The planner's guard (issue 26), only where it is on (a config without it reports as
// before): design::SiteGainBound of the site parameters the guard gets, signed, and
// guard_open (1: the planner lays buffers there).
void AddGuard(const GuardOptions& guard, io::KeyValueReport* out);
// The AV speeds of the meter table: 0, step, 2 step, ... below the road's free speed.
// vsl::InputError unless step > 0 ("--speed-step").
std::vector<double> MeterTableSpeeds(const design::GreenshieldsFd& road, double step_mps);

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_CONTROLLABILITY_REPORT_H_
