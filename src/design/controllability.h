// Can a Lagrangian buffer raise the throughput of a capacity-drop bottleneck at all?
// The bound that the PDE-ODE model's own equations allow (`vsl analyze`), and the moving
// meter the preventive buffer (buffer_design.h, mode "preventive") is built from.
//
// 1. Moving meter. An AV driving at w < gamma with the flux constraint of the paper
//    (eq. E:main, F_alpha = alpha rho_max (gamma - w)^2 / (4 gamma)) lets through, when the
//    constraint is active, the flow of the downstream state of its non-classical shock,
//      q_meter(w) = f(rho_chk(w)) = F_alpha(w) + w rho_chk(w),
//      rho_chk(w) = rho_max (gamma - w) / (2 gamma) (1 - sqrt(1 - alpha))
//    (Delle Monache & Goatin 2014, Definition "Riemann Solution" of the paper). With
//    s = sqrt(1 - alpha) this is
//      q_meter(w) = rho_max / (4 gamma) (gamma - w) (alpha gamma + (1 - s)^2 w),
//    strictly decreasing on [0, gamma] (q' = rho_max / (4 gamma) [(1 - s)^2 (gamma - 2 w) -
//    alpha gamma] < 0 since (1 - s)^2 < alpha), from the ceiling alpha Q_max at w = 0
//    (Q_max = gamma rho_max / 4) to 0 at w = gamma. A slower AV passes MORE flow: the
//    meter is opened by slowing down, never by speeding up.
// 2. Capacity-drop zone (src/model/dynamic_zone.h): metered capacity q_cap (the best flow
//    it takes while free) and dropped discharge q_drop (what it serves once broken down).
//    The one-lane car-following law (MeterLaw below) has the opposite slope.
// 3. Gain bound. Only a meter whose flow lies in (q_drop, q_cap] can beat no control: above
//    q_cap the zone breaks down anyway, below q_drop the meter itself is the tighter
//    bottleneck. The best meter flow any AV at w >= w_min (the slowest target speed the
//    design allows) can hold is q_best = min((1 - margin) q_cap, max_{w >= w_min} q_meter(w))
//    (= q_meter(w_min) for the decreasing alpha law), so the
//    discharge rate can rise by at most q_best - q_drop while the uncontrolled zone is
//    broken down. Over an episode, a point-queue (vertical queue) model of the zone under
//    the nominal demand d(t) turns that into vehicles: without control the zone serves
//    min(d + queue, q_cap) until the first time d exceeds q_cap, then q_drop while a queue
//    stands (capacity drop with hysteresis, recovery when the queue is gone); with the
//    ideal meter it serves min(d + queue, q_best), never breaking down. Both ignore travel
//    time and the meter's own start-up losses, so the difference is an upper bound on what
//    any buffer of this design can gain on that demand.
// 4. Flows between the meter and the bottleneck (the microsimulation's weave: an on-ramp
//    joins at the zone's start, an off-ramp leaves at its end, and the bottleneck flow is
//    counted on the mainline downstream). A meter flow q reaches the bottleneck as
//    s q + j (s = through_share, the share of the metered flow that passes the bottleneck;
//    j = joining_veh_per_s, the unmetered flow that joins in between). q_cap, q_drop, the
//    meter target and the demand are bottleneck flows; the meter ceiling and the meter table
//    are meter flows; the best meter flow and speed answer "which AV speed makes the
//    bottleneck carry q_best": q_meter(w) = (q_best - j) / s. s = 1, j = 0 (the default) is
//    steps 1-3 as written.
#ifndef VSL_SRC_DESIGN_CONTROLLABILITY_H_
#define VSL_SRC_DESIGN_CONTROLLABILITY_H_

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "src/design/fundamental_diagram.h"

namespace vsl::design {

// The AVs' flux-constraint law (src/model/road.h, AvLaw): the paper's alpha, or the one-lane
// car-following law, where nobody passes and the AV's platoon flows at
//   q_cf(w) = w / (s + w T)   (s = jam_spacing_m = s0 + length, T = time_headway_s).
// The simulator realises it as the alpha shock with alpha = alpha_cf(w)
// (src/model/flux.h, CarFollowingAlpha), so its meter is step 1 with that alpha:
//   q_meter(w) = min(q_cf(w), rho_max (gamma^2 - w^2) / (4 gamma)),
// the second term being the tangent state's flux (alpha = 1: above it the AV constrains
// nothing). Unlike the alpha law it is increasing up to where the two meet (w*): in one
// lane a FASTER AV passes more, and a stopped one blocks the lane (q_meter(0) = 0).
struct MeterLaw {
  double alpha = 0.6;           // kAlpha: (0, 1)
  bool car_following = false;   // the one-lane law instead of alpha
  double jam_spacing_m = 7.0;   // s, > 0
  double time_headway_s = 1.2;  // T, > 0
  // alpha at AV speed w: alpha, or alpha_cf(w).
  double AlphaAt(const GreenshieldsFd& fd, double w) const;
};

// q_meter(w) of step 1 (veh/s); w is clamped to [0, gamma]. alpha in (0, 1].
double MeterFlow(const GreenshieldsFd& fd, double alpha, double w);
double MeterFlow(const GreenshieldsFd& fd, const MeterLaw& law, double w);
// The meter's largest flow over AV speeds in [w_min, gamma] and the speed that gives it:
// alpha law w_min (q_meter decreasing); car-following law max(w_min, w*), w* found by
// bisection of q_cf(w) = tangent flux (q_cf increasing, the tangent flux decreasing).
struct MeterPeak {
  double flow_veh_per_s = 0.0;
  double speed_mps = 0.0;
};
MeterPeak MeterCeiling(const GreenshieldsFd& fd, const MeterLaw& law, double w_min);
// The speed at which an AV meters q: alpha law MeterSpeed below; car-following law the w on
// the increasing branch, w = q s / (1 - q T) (nullopt when that w is past w*, i.e. q is
// above the meter's peak); 0 when q <= 0.
std::optional<double> MeterSpeed(const GreenshieldsFd& fd, const MeterLaw& law, double q);
// The inverse of MeterFlow: the unique w in [0, gamma] with q_meter(w) = q (closed form of
// the quadratic in step 1). nullopt when q > alpha Q_max (no AV speed meters that much);
// gamma when q <= 0.
std::optional<double> MeterSpeed(const GreenshieldsFd& fd, double alpha, double q);
// Free-branch density of flow q on the FD: the root of f(rho) = q below rho_max / 2
// (rho_max / 2 when q >= Q_max, 0 when q <= 0).
double FreeDensityAtFlow(const GreenshieldsFd& fd, double q);

struct ControllabilityInput {
  GreenshieldsFd road;                     // the corridor's FD (Q_max = gamma rho_max / 4)
  MeterLaw law;                            // the AVs' law: law.alpha in (0, 1), or car_following
  double metered_capacity_veh_per_s = 0;   // q_cap of the bottleneck zone
  double dropped_discharge_veh_per_s = 0;  // q_drop
  double min_speed_mps = 2.0;              // w_min: slowest buffer speed the design allows
  double margin = 0.0;                     // the meter aims at (1 - margin) q_cap
  std::function<double(double)> demand;    // d(t), veh/s, nominal episode demand
  double duration_s = 0.0;                 // episode length
  double dt_s = 1.0;                       // point-queue integration step
  std::vector<double> table_speeds_mps;    // w at which to tabulate q_meter (report)
  double through_share = 1.0;              // s of step 4, (0, 1]
  double joining_veh_per_s = 0.0;          // j of step 4, >= 0 and < q_drop
  // One lane (issue 16): the zone holds any platoon broken down (microsim::ZoneLaw::
  // PlatoonLocks), so no meter gains whatever q_best is. Read by SiteGainBound only: `vsl
  // analyze` prints it apart (zone_platoon_locks) and AnalyzeControllability ignores it.
  bool platoon_locks = false;
  // Step 4's map: a meter flow q at the bottleneck, s q + j, and its inverse.
  double AtBottleneck(double q_meter) const { return through_share * q_meter + joining_veh_per_s; }
  double MeterFlowFor(double q_bottleneck) const {
    return (q_bottleneck - joining_veh_per_s) / through_share;
  }
};

struct ControllabilityReport {
  double road_capacity_veh_per_s = 0;      // Q_max
  double meter_ceiling_veh_per_s = 0;      // max_w q_meter(w) (alpha law: alpha Q_max at w = 0)
  double meter_ceiling_speed_mps = 0;      // the w of that maximum
  double metered_capacity_veh_per_s = 0;   // q_cap
  double dropped_discharge_veh_per_s = 0;  // q_drop
  double capacity_drop_fraction = 0;       // 1 - q_drop / q_cap
  double meter_target_veh_per_s = 0;       // (1 - margin) q_cap
  double best_meter_flow_veh_per_s = 0;    // q_best, at the bottleneck
  double best_meter_speed_mps = 0;         // w with s q_meter(w) + j = q_best (>= w_min)
  double best_metered_flow_veh_per_s = 0;  // that q_meter(w) = (q_best - j) / s
  // Speeds whose meter lies in (q_drop, meter target]: [lo, hi]; empty when lo > hi.
  double useful_speed_lo_mps = 0, useful_speed_hi_mps = 0;
  double rate_gain_bound_veh_per_s = 0;  // max(0, q_best - q_drop)
  double rate_gain_bound_pct = 0;        // ... relative to q_drop
  double excess_volume_veh = 0;          // int max(0, d - q_cap) dt
  double peak_demand_veh_per_s = 0;
  double none_served_veh = 0, meter_served_veh = 0;  // point-queue model, step 3
  double throughput_gain_bound_pct = 0;              // (meter - none) / none * 100
  bool controllable = false;                         // rate and episode bounds both > 0
  std::string reason;                                // one line when not controllable
  std::vector<double> table_speeds_mps, table_meter_flow_veh_per_s;
};

// Throws vsl::InputError on invalid input (non-finite, alpha outside (0, 1), q_drop > q_cap,
// no demand, duration <= 0).
ControllabilityReport AnalyzeControllability(const ControllabilityInput& in);

// The guard of issue 26: the demand-free part of step 3 for one site's calibrated
// parameters (in.road, law, q_cap, q_drop, w_min, margin, through_share, joining,
// platoon_locks; in.demand, duration_s, dt_s and the table are not read). It is the one
// computation of q_best and of the rate bound: AnalyzeControllability (`vsl analyze`) takes
// both from it, and the control pipeline (src/control/pipeline.h) lays a buffer at a site
// only where positive(), so the planner and `vsl analyze` cannot disagree.
struct SiteBound {
  MeterPeak peak_above_min;              // MeterCeiling(road, law, w_min), a meter flow
  double at_min_veh_per_s = 0;           // that peak at the bottleneck (step 4)
  double best_meter_flow_veh_per_s = 0;  // q_best = min((1 - margin) q_cap, at_min)
  double rate_gain_veh_per_s = 0;        // q_best - q_drop, signed (< 0: a meter costs)
  double rate_gain_pct = 0;              // ... relative to q_drop
  bool platoon_locks = false;            // in.platoon_locks
  // No platoon lock and q_best > q_drop: only then can a buffer raise the discharge.
  bool positive() const { return !platoon_locks && rate_gain_veh_per_s > 0.0; }
};
// Throws vsl::InputError on invalid site parameters (the checks of AnalyzeControllability
// that do not concern the demand).
SiteBound SiteGainBound(const ControllabilityInput& in);

}  // namespace vsl::design

#endif  // VSL_SRC_DESIGN_CONTROLLABILITY_H_
