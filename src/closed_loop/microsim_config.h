// The tables of a `vsl microsim` config that `vsl microsim` and `vsl analyze` read alike
// (issue 26): [action] with the "off" band, and the guard's site parameters, so that the
// planner's guard in the closed loop and `vsl analyze` use the same numbers and the same
// function (design::SiteGainBound).
//
// Site parameters (MicrosimSiteInput) in the SUMO corridor's own terms, counted where the
// microsim counts its throughput (the mainline downstream of the zone): the planner's FD
// ([fd]) and AV law ([buffer]), the zone's measured capacity ([buffer]
// metered_capacity_veh_per_s) and dropped discharge ([analysis]
// dropped_discharge_veh_per_s; `vsl calibrate` writes both), the design's floor and margin,
// and with [ramps] step 4 of controllability.h: 1 - ramps.off_share of the metered mainline
// flow passes there and the on-ramp joins unmetered (its smallest flow over the run: the
// knots and the run's ends; it is linear in between). One lane with the car-following law:
// the zone's platoon lock (microsim::ZoneLaw::PlatoonLocks). Also the demand of [demand] and
// [ramps] (a platoon demand, demand.mode = "platoon", at its rate) and the run's duration,
// for AnalyzeControllability.
#ifndef VSL_SRC_CLOSED_LOOP_MICROSIM_CONFIG_H_
#define VSL_SRC_CLOSED_LOOP_MICROSIM_CONFIG_H_

#include "src/control/control_options.h"
#include "src/io/config.h"
#include "src/microsim/scenario.h"

namespace vsl::closed_loop {

// [action] of a microsim config (optional): the bounds of --controller sweep and of
// constant:<rho_b>, in the policy's training units (rho_b_min_veh_per_m in (0, 10],
// rho_b_max_veh_per_m in (rho_b_min, 10], both required in the table), and
// off_band_veh_per_m (>= 0, default 0): > 0 says that the policy's range includes "off", so
// sweep adds constant:off and the guard is on by default. All 0 without the table.
struct MicrosimAction {
  double rho_b_min_veh_per_m = 0.0;
  double rho_b_max_veh_per_m = 0.0;
  double off_band_veh_per_m = 0.0;
};
MicrosimAction ParseMicrosimAction(const io::Config& config);

// The site parameters of the header comment.
design::ControllabilityInput MicrosimSiteInput(const microsim::MicrosimOptions& sim,
                                               const design::DesignOptions& design,
                                               double q_drop_veh_per_s);

// The planner's options of a microsim config: control::ParseControlOptions with the guard
// on by default where action.off_band_veh_per_m > 0 ([guard] enabled overrides), and, with
// the guard on, its site parameters (MicrosimSiteInput with [analysis]).
control::ControlOptions ParseMicrosimPlan(const io::Config& config,
                                          const microsim::MicrosimOptions& sim,
                                          const MicrosimAction& action);

}  // namespace vsl::closed_loop

#endif  // VSL_SRC_CLOSED_LOOP_MICROSIM_CONFIG_H_
