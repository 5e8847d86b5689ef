// The hierarchy's lower level (paper, "Vehicle Controllers": the AV receives the target
// speed and the ACC gap setting [V_ACC, X_gap] and keeps its own car following; "tracking is
// not enforced"). Torch- and SUMO-free: Microsim (microsim.h) feeds it the AV's state and its
// leader every SUMO step and sends the result through libsumo.
//
// Two modes ([av_controller] mode):
//   "cap"               the target is the AV's maximum speed (libsumo Vehicle::setMaxSpeed)
//                       and the gap setting its IDM time headway (setTau): SUMO's IDM drives.
//   "follower_stopper"  the FollowerStopper of Stern et al., "Dissipation of stop-and-go
//                       waves via control of autonomous vehicles: Field experiments",
//                       Transp. Res. C 89 (2018) 205-221, eqs. (2)-(4), as analysed by
//                       Bhadani et al., "Dissipation of emergent traffic waves in stop-and-go
//                       traffic using a supervisory controller", IEEE CDC 2018. It commands
//                       the next speed (Vehicle::setSpeed) every step.
//
// FollowerStopper, for own speed v, leader speed v_l, bumper-to-bumper gap dx and desired
// speed U (Stern et al. eq. (2)-(4)):
//   dv_- = min(v_l - v, 0)
//   dx_k = dx0_k + T_k v_l + dv_-^2 / (2 d_k),   k = 1, 2, 3                         (2)
//   v'   = min(max(v_l, 0), U)                                                      (3)
//   v_cmd = 0                                          dx <= dx_1
//         = v' (dx - dx_1) / (dx_2 - dx_1)             dx_1 < dx <= dx_2
//         = v' + (U - v') (dx - dx_2) / (dx_3 - dx_2)  dx_2 < dx <= dx_3
//         = U                                          dx > dx_3                       (4)
// with Stern et al.'s dx0 = (4.5, 5.25, 6.0) m and d = (1.5, 1.0, 0.5) m/s^2.
// Two departures, both ours:
//  - T_k v_l (T_k = band_time_gap_factors[k] x the gap setting's time headway): Stern et
//    al. ran at 0-10 m/s on a ring, where fixed bands suffice; at 30 m/s a 6 m band is no
//    gap. The FollowerStopper settles at dx_2 behind a leader slower than U (v_cmd = v_l
//    there), so factor 1 on band 2 makes the ACC gap setting the steady time headway; band
//    1 (stop) is the minimum gap, band 3 where the AV drives at U again. The term takes the
//    leader's speed, not the AV's: with the AV's own speed in the band edges, the command
//    at dt = 0.5 s feeds back on itself with gain k T (k = (U - v') / (dx_3 - dx_2), about
//    1.5 1/s at 15 m/s) and chatters +-0.4 m/s around the leader's speed for good
//    (measured on the synthetic constant leader of vehicle_controller_test.cc); at the
//    equilibrium v = v_l the two agree.
//  - U = target + v_catch sat((dx - dx_3) / band): the gap-closing term of Stern et al.'s
//    second controller, "PI with saturation" (eq. (7): v_target = U + v_catch
//    min(max((dx - g_l) / (g_u - g_l), 0), 1), v_catch = 1 m/s, g_u - g_l = 30 - 7 m), with
//    g_l at band 3: behind a leader faster than the target the AV does not let an open gap
//    grow without bound. U is capped at the lane's speed limit.
// The command is then limited to what the vehicle can do in one step dt,
//   v_next = clamp(v_cmd, max(0, v - b dt), v + a dt)   (a, b: the AV vType's IDM values),
// and SUMO's own checks stay on (speed mode 31: safe speed of the car-following model,
// maximum acceleration and deceleration), so v_next is an upper bound SUMO may lower; where
// SUMO's car following would brake harder than b, Microsim hands the AV back to it for the
// step (the failsafe, microsim.h).
// Minimum gap: behind a leader that brakes at most b, the gap never falls below
// dx0_1 - b dt^2 (one step of reaction at the bound; vehicle_controller_test.cc).
#ifndef VSL_SRC_MICROSIM_VEHICLE_CONTROLLER_H_
#define VSL_SRC_MICROSIM_VEHICLE_CONTROLLER_H_

#include <array>
#include <limits>
#include <string>
#include <vector>

namespace vsl::microsim {

enum class AvControlMode { kCap, kFollowerStopper, kGapOpener };

// "gap_opener" (issue 26 item 4): a wave-damping upper layer in the form of the authors'
// gap-opening AV controller (il-traffic's NonLocalTrafficFLowHarmonizer, as summarised in
// ../shared/notes/paper_simulator_anchor.md; our implementation) whose desired speed U is
// the FollowerStopper's target; the FollowerStopper (above, without its catch-up term, since
// the headway term closes gaps) stays the safety layer, so its minimum-gap guarantee holds
// for any U. Every step dt, for own speed v, leader speed v_l, gap s, time headway
// h = s / max(v, 0.1 m/s) (no leader: h = inf) and the plan's reference r:
//   r_f   <- r_f + dt / (tau_r + dt) (r_in - r_f)        r_in: GapOpenerReference, from the
//                                                        plan's target at x + d_i (the
//                                                        offsets reference_lookahead_m)
//   v_lf  <- v_lf + dt / (tau_l + dt) (v_l - v_lf)       (no leader: v_lf = v)
//   w     = clip((h - h_lo) / (h_hi - h_lo), 0, 1)       trust the reference at open gaps
//   U*    = w r_f + (1 - w) U_prev + k_h clip(h - h*, -h*, h_max - h*) + k_v (v_lf - v)
//           (both corrections 0 without a leader)
//   U     = clip(U*, U_prev - d_U dt, U_prev + a_U dt), then
//   U     = clamp(min(U, v_safe), 0, speed limit),
//           v_safe = max(0, min(v_l + (s - s_min - h_min v) / tau_s,      (the authors')
//                               sqrt(v_l^2 + 2 b_s (s - s_min)) - b_s dt))  (stopping)
//           the second term: a leader braking at b_s to a stop is followed by braking at
//           b_s with one step of reaction (the kinematic safe speed of Gipps 1981 with
//           equal decelerations), which the authors' linear term does not cover when the
//           AV closes in fast from an open gap
// The AV thus drives at the slowly varying reference (the smoothed TSE when the buffer is
// off) while its gap absorbs the leader's oscillation; below h_lo it holds its last desired
// speed and lets the headway and leader terms open the gap. U_prev starts at v when the AV
// comes under control (GapOpenerState::initialised).
// How the targets ahead make the reference r_in: "mean" of T(x + d_i), or "braking":
// min_i sqrt(T(x + d_i)^2 + 2 a_r d_i), the highest speed from which a constant deceleration
// a_r (reference_decel_mps2) reaches every target ahead by its point (the CLEAR planner's
// approach ramp at -0.1 m/s^2 to the buffer, paper_simulator_anchor.md), so the AV slows for
// a slower stretch ahead no earlier than that ramp needs.
enum class GapOpenerReferenceMode { kMean, kBraking };

struct GapOpenerOptions {
  GapOpenerReferenceMode reference = GapOpenerReferenceMode::kMean;
  double reference_decel_mps2 = 0.1;  // a_r ("braking")
  // The defaults are the values tuned on one-lane development seeds (docs/microsim.md); the
  // deployed RL controller got the target at +200 / +500 / +1000 m, which slows too late.
  std::vector<double> reference_lookahead_m = {0.0, 1000.0, 2000.0, 3000.0};
  double reference_time_constant_s = 60.0;  // tau_r: smoothing of the reference in time
  double leader_filter_s = 5.0;             // tau_l
  double blend_low_headway_s = 1.0;         // h_lo (authors: clip(h - 1, 0, 1))
  double blend_high_headway_s = 2.0;        // h_hi
  double time_headway_s = 2.5;              // h* (authors: th - 2 s)
  double max_headway_s = 4.0;               // h_max: the headway term saturates there
  double headway_gain_mps_per_s = 0.2;      // k_h (per step)
  double leader_gain = 0.1;                 // k_v (per step)
  double accel_mps2 = 0.5;                  // a_U: rate limit of U upwards
  double decel_mps2 = 1.0;                  // d_U: rate limit of U downwards
  double safe_time_constant_s = 5.0;        // tau_s (authors: 5 s)
  double safe_min_gap_m = 5.0;              // s_min (authors: 5 m)
  double safe_min_headway_s = 0.5;          // h_min (authors: 0.5 s)
  double safe_decel_mps2 = 1.5;             // b_s (the vType's b in the shipped configs)
  // dx0_k of the FollowerStopper below (GapOpenerLowerLayer), in place of
  // standstill_gaps_m: Stern et al.'s 4.5 / 5.25 / 6 m keep an AV 3.25 m further behind its
  // leader than an IDM human (s0 = 2 m) at every speed, which costs a saturated zone's
  // discharge about 0.5% at 4% AVs (one lane, development seeds 2-3).
  std::array<double, 3> standstill_gaps_m = {2.0, 2.75, 3.5};
  // Throws vsl::InputError naming `prefix`.<key> and the value.
  void Validate(const std::string& prefix = "av_controller.gap_opener") const;
};

// "mean" | "braking" -> mode; false when the name is unknown.
bool ParseGapOpenerReference(const std::string& name, GapOpenerReferenceMode* mode);
const char* GapOpenerReferenceName(GapOpenerReferenceMode mode);
// r_in from the plan's targets at the offsets (targets_mps[i] at x + reference_lookahead_m[i]).
// std::invalid_argument when the sizes differ.
double GapOpenerReference(const GapOpenerOptions& o, const std::vector<double>& targets_mps);

// The gap opener's memory of one AV.
struct GapOpenerState {
  bool initialised = false;
  double desired_mps = 0.0;          // U_prev
  double leader_filtered_mps = 0.0;  // v_lf
  double reference_mps = 0.0;        // r_f
};

struct VehicleControllerOptions {
  AvControlMode mode = AvControlMode::kCap;
  std::array<double, 3> standstill_gaps_m = {4.5, 5.25, 6.0};     // dx0_k (Stern et al. 2018)
  std::array<double, 3> band_decels_mps2 = {1.5, 1.0, 0.5};       // d_k (Stern et al. 2018)
  std::array<double, 3> band_time_gap_factors = {0.5, 1.0, 1.5};  // T_k / T_gap (ours)
  double catch_up_speed_mps = 1.0;  // v_catch (Stern et al. 2018, PI with saturation)
  double catch_up_band_m = 23.0;    // g_u - g_l (Stern et al. 2018: 30 m - 7 m)
  GapOpenerOptions gap_opener;      // mode "gap_opener" only
  // [a, b) (m from the corridor start), or empty: where the AVs drive as humans (their
  // vType's car following, as zone.avs_controlled = false does inside the zone) whatever the
  // plan says. Where a standing queue feeds a bottleneck, its discharge is decided from the
  // queue's front to where the leaving vehicles are back at speed: an AV that follows a
  // target below its neighbours' speed there opens a gap nobody fills or leaves the queue's
  // front slower (a moving bottleneck on the discharge), and smoothing has no wave to damp
  // there (docs/theory.md, "Where the weave's discharge is lost").
  std::vector<double> release_region_m;
  // Throws vsl::InputError naming `prefix`.<key> and the value: bands strictly
  // increasing in dx0, positive decels, factors >= 0 and increasing, catch-up >= 0.
  void Validate(const std::string& prefix = "av_controller") const;
};

// Whether position x (m) lies in o.release_region_m (false when it is empty).
bool InReleaseRegion(const VehicleControllerOptions& o, double x_m);

// "cap" | "follower_stopper" | "gap_opener" -> mode; false when the name is unknown.
bool ParseAvControlMode(const std::string& name, AvControlMode* mode);
const char* AvControlModeName(AvControlMode mode);

// One AV's view at the start of a step.
struct ControllerInput {
  double speed_mps = 0.0;
  double leader_speed_mps = 0.0;
  double gap_m = std::numeric_limits<double>::infinity();  // bumper to bumper; inf: no leader
  double target_mps = 30.0;       // the plan's target at the AV (gap_opener: its look-ahead mean)
  double time_gap_s = 1.2;        // the gap setting's time headway
  double speed_limit_mps = 30.0;  // of the AV's lane
};

// The three band edges dx_1 < dx_2 < dx_3 of eq. (2) for this input.
std::array<double, 3> FollowerStopperBands(const VehicleControllerOptions& o,
                                           const ControllerInput& in);
// Desired speed U: target plus the gap-closing term, capped at the speed limit.
double FollowerStopperDesiredSpeed(const VehicleControllerOptions& o, const ControllerInput& in);
// v_cmd of eq. (4) (not yet rate-limited).
double FollowerStopperCommand(const VehicleControllerOptions& o, const ControllerInput& in);
// v_next = clamp(v_cmd, max(0, v - decel dt), v + accel dt).
double NextSpeed(const VehicleControllerOptions& o, const ControllerInput& in, double accel_mps2,
                 double decel_mps2, double dt_s);
// The gap opener's desired speed U for this step (header comment), updating *state; the
// caller passes U as the FollowerStopper's target (with catch_up_speed_mps = 0).
double GapOpenerDesiredSpeed(const GapOpenerOptions& o, const ControllerInput& in, double dt_s,
                             GapOpenerState* state);
// The FollowerStopper options the gap opener drives with: o without the catch-up term and
// with the opener's standstill gaps.
VehicleControllerOptions GapOpenerLowerLayer(const VehicleControllerOptions& o);

// The gap beyond which the controller has no use for its leader: dx_3 behind a stopped
// leader at the speed limit, plus the catch-up band (Microsim's leader search distance).
double LeaderLookahead(const VehicleControllerOptions& o, double speed_limit_mps,
                       double time_gap_s);

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_VEHICLE_CONTROLLER_H_
