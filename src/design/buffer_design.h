// Buffer and deceleration-area design (paper, section "Buffer Design", "Designing the
// Speed Profile", Figure buffer_area_construct). One implementation, used by both the RL
// environment (envs/, model density on the grid) and the runtime planner (src/planner,
// density rho~ from the calibrated FD of the segment speeds).
//
// Inputs on a grid x_0 < ... < x_{n-1} (m): the smoothed speed vbar (kernel_smoothing.h),
// the density rho (veh/m), the standing-bottleneck head x_bn (bottleneck_identification.h)
// and the buffer density rho_b chosen by the policy. Between grid points rho and vbar
// are linear (constant outside), like SpeedProfile.
//
// 1. Queue area: the continuous stretch [x_q, x_bn] upstream of x_bn where
//    rho > queue_density_veh_per_m (rho evaluated at x_bn and at the grid points below
//    it; the stretch ends at the first grid point, going upstream, at or below the
//    threshold, located exactly by linear interpolation). No queue -> no buffer.
// 2. Buffer length l_b, eq. l_b:  l_b = (1/rho_b) int_{x_bn - l_b}^{x_bn} rho(x) dx,
//    i.e. a root of g(l) = rho_b l - M(l), M(l) = int_{x_bn-l}^{x_bn} rho. l = 0 is always
//    a (trivial) root; we take the SMALLEST root l > 0 where g crosses from negative to
//    >= 0: the shortest stretch that, at density rho_b, holds exactly the vehicles in it.
//    Bracketing: g is evaluated exactly at the grid points going upstream from x_bn until
//    the sign changes, then the root inside that piece (g quadratic there) is refined by
//    safeguarded Newton-bisection to solver_tolerance_m. Outcomes (BufferStatus):
//      kConverged       root found in (0, l_max];
//      kRhoBAboveQueue  rho_b >= rho just upstream of x_bn (g >= 0 near 0): l_b = 0, the
//                       queue is already at or below the requested density; no buffer;
//      kClampedToMax    rho_b below the mean density of every stretch up to
//                       l_max = min(max_buffer_length_m, x_bn - x_0): no root on the road
//                       or within the limit; l_b = l_max (a buffer that cannot hold the
//                       queue at rho_b: the policy asked for too low a density).
//    Closed forms (tests): uniform queue q on [x_bn - L, x_bn], density rho_0 < rho_b
//    upstream: l_b = (q - rho_0) L / (rho_b - rho_0) when rho_b < q (= q L / rho_b for
//    rho_0 = 0), which is > L; l_b = 0 when rho_b >= q.
// 3. Buffer speed u_b = max(FD speed at rho_b, min_target_speed_mps).
// 4. Deceleration area upstream of the buffer start x_s = x_bn - l_b, with constant
//    deceleration a_d:  l_d = (vbar(x_s - l_d)^2 - u_b^2) / (2 a_d) (paper's l_d equation,
//    with the buffer speed u_b at x_s). This fixed point is the first point upstream of
//    x_s where the ramp  u(x) = sqrt(u_b^2 + 2 a_d (x_s - x))  meets vbar (u >= vbar),
//    found by the same scan + bisection. On (x_s - l_d, x_s] u < vbar, so the final
//    target there is the ramp itself and the kinematic deceleration (u^2)'/2 = a_d never
//    exceeds a_d; at x_s - l_d it joins vbar continuously. Outcomes (DecelStatus):
//      kNone            no buffer (l_b = 0);
//      kNotNeeded       vbar(x_s) <= u_b: traffic already arrives slower than u_b, l_d = 0;
//      kConverged       ramp meets vbar at x_s - l_d inside the grid;
//      kReachesGridStart the ramp stays below vbar up to x_0: the ramp covers the whole
//                       upstream road (l_d = x_s - x_0), still no jump in the target.
// 5. Designed profile: u_b on [x_s, x_bn], the ramp on [x_s - l_d, x_s), +inf elsewhere.
//    Final target = min(designed, vbar) at every grid point, then a backward sweep from x_bn
//    caps u_i <= sqrt(u_{i+1}^2 + 2 a_d (x_{i+1} - x_i)) so that the deceleration of the whole
//    target upstream of x_bn (also where vbar itself drops into the queue) is <= a_d;
//    target <= vbar always;
//    no standing bottleneck (x_bn = nullopt) or no buffer -> target == vbar exactly.
//    min_target_speed_mps only floors u_b (never lifts the target above vbar).
// 6. ACC gap rule (max_headway, 0/1/2, DESIGN.md section 8): gap_in_buffer (default 2)
//    on [x_s, x_bn] so the gap opens and the buffer forms, gap_in_deceleration (1) on
//    [x_s - l_d, x_s), gap_elsewhere (0) everywhere else (and everywhere when no buffer).
//
// Mode "preventive" (DesignOptions::mode = kPreventive; an extension beyond the paper,
// see controllability.h for the meter it relies on). The paper's buffer only exists once
// a queue stands at x_bn (step 1), i.e. after the capacity-drop zone has broken down, and
// u_b = V(rho_b) is faster than that queue; in the LWR + dynamic-zone model it cannot
// raise the discharge (README, "Finding"). The preventive buffer acts BEFORE breakdown:
// it lays a stretch of slow AVs upstream of x_bn whenever the traffic approaching the
// bottleneck carries more vehicles than the zone can take at its metered capacity, so the
// AVs meter the flow (moving bottlenecks with non-classical shocks) and the excess is
// stored upstream instead of breaking the zone down. With q_cap the zone's metered
// capacity (metered_capacity_veh_per_s) and the AVs' alpha:
//  P1. Meter target q_t = (1 - release_margin) q_cap and its free-flow density
//      rho_m = f^{-1}_free(q_t) (FreeDensityAtFlow).
//  P2. Predicted excess: the vehicles on the approach beyond what a free flow at the
//      metered rate holds,  E = int_{x_bn - L}^{x_bn} max(0, rho(x) - rho_m) dx,
//      L = min(lookahead_m, x_bn - x_0), exact for the piecewise-linear rho. Traffic denser
//      than rho_m is either free flow above q_t (it will overload the zone when it
//      arrives) or vehicles already stored behind the meter (they must be released at
//      most at q_t). So E is the predicted excess and the stored queue in one number, and
//      the buffer stays on while stored vehicles remain upstream.
//  P3. E < min_excess_veh: no buffer (kNoExcess), target = vbar: light traffic is never
//      slowed.
//  P4. Buffer speed u_b = max(V(rho_b), w_release, min_target_speed_mps), where w_release
//      = MeterSpeed(q_t) is the speed at which an AV meters exactly q_t (0 when
//      alpha Q_max < q_t). q_meter is decreasing in w, so the release through the stretch
//      is q_meter(u_b) <= q_t: paced below the zone's margin whatever rho_b the policy
//      asks for; a lower rho_b (faster u_b) meters less. Summary: meter_flow_veh_per_s.
//      One-lane car-following law (car_following): q_meter increases with w up to its
//      peak, so the bound turns round: u_b = max(min(V(rho_b), w_release),
//      min_target_speed_mps), w_release the speed whose platoon flows at q_t (the peak's
//      speed when q_t is above the peak); a higher rho_b (slower u_b) meters less.
//  P5. Stretch length. AVs carry what they store: a vehicle queued behind an AV of the
//      stretch travels with it (the pocket between two AVs moves at u_b, the states of
//      the non-classical shock on both sides move at the same speed), and it is released
//      at up to f(rho_hat(u_b)) > q_t when that AV leaves at x_bn. So the stretch is a
//      delay line: it holds a stored vehicle for at most l_b / u_b. Two conditions size it:
//        storage   l_b >= E / (rho_s - rho_m)  (the analogue of eq. l_b: the stretch at
//                  rho_s = FD density of u_b holds rho_s - rho_m vehicles per metre more
//                  than the metered flow);
//        holding   l_b >= u_b hold_time_s       (the excess is held hold_time_s before it
//                  reaches x_bn, long enough for the surge to pass);
//      l_b = max of the two, clamped to l_max (kConverged below l_max, kClampedToMax at it,
//      also when rho_s <= rho_m). A long stretch also keeps many AVs in it at any time, so
//      the meter has no gaps.
//  P6. Steps 4-6 above unchanged: deceleration ramp to u_b, min with vbar, backward sweep,
//      ACC gaps.
// release_before_m (both modes) moves the stretch's downstream end to x_e = x_bn -
// release_before_m: [x_e - l_b, x_e] instead of [x_bn - l_b, x_bn] (l_max and the sweep
// measured from x_e); the excess and the queue are still measured at x_bn.
// "No buffer" (issue 26): rho_b = 0 is the action "off" (a buffer of density 0, u_b = V(0) =
// gamma, the speed limit: no AV meters anything). At a site it gives status kOff and the
// paper pipeline's else-branch, target = vbar and gap_elsewhere exactly (no ramp, no sweep).
// The control layer maps the policy's action onto it (src/control/buffer_policy.h,
// RhoBOfAction: an action above rho_b_max in the opt-in band [action] off_band_veh_per_m).
// The design is stateless (same inputs, same target), so the env and the planner share it.
#ifndef VSL_SRC_DESIGN_BUFFER_DESIGN_H_
#define VSL_SRC_DESIGN_BUFFER_DESIGN_H_

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "src/design/controllability.h"
#include "src/design/fundamental_diagram.h"

namespace vsl::design {

enum class BufferMode { kPaper, kPreventive };
const char* BufferModeName(BufferMode m);  // "paper" | "preventive"

struct DesignOptions {
  BufferMode mode = BufferMode::kPaper;  // see the header comment
  GreenshieldsFd fd;                     // u_b = fd.Speed(rho_b)
  double queue_density_veh_per_m = 0.1;  // queue area threshold, in (0, fd.rho_max)
  double decel_mps2 = 0.5;               // a_d > 0
  double max_buffer_length_m = 3000.0;   // l_max > 0
  double min_target_speed_mps = 2.0;     // >= 0, floor of u_b, < fd.gamma
  double solver_tolerance_m = 1e-3;      // > 0, root tolerance for l_b and l_d
  int gap_in_buffer = 2;                 // each in {0, 1, 2}
  int gap_in_deceleration = 1;
  int gap_elsewhere = 0;
  // Preventive mode only (P1-P5):
  double metered_capacity_veh_per_s = 0.0;  // q_cap of the bottleneck, > 0 (all lanes)
  // The AVs' flux-constraint law (controllability.h, MeterLaw): law.alpha in (0, 1), or
  // the one-lane car-following law (law.car_following; law.jam_spacing_m = s0 + vehicle
  // length > 0, law.time_headway_s = T > 0). Keys buffer.alpha, av_law, jam_spacing_m,
  // time_headway_s.
  MeterLaw law;
  // Both modes (issue 16, both 0 by default: the design as before):
  // The buffer stretch ends release_before_m upstream of x_bn, so that AVs are back at vbar
  // when they reach the bottleneck (>= 0; with a linear target between grid points, one
  // grid step keeps the whole zone free of the buffer).
  double release_before_m = 0.0;
  // Gradual switch-on, applied by the control pipeline (src/control/pipeline.h), which
  // remembers since when a lane's buffer is on: the floor of u_b falls linearly from
  // fd.gamma to min_target_speed_mps over switch_on_s (>= 0; 0: at once).
  double switch_on_s = 0.0;
  double release_margin = 0.05;  // meter target (1 - margin) q_cap, [0, 1)
  double min_excess_veh = 5.0;   // E below this: no buffer, >= 0
  double hold_time_s = 1200.0;   // P5 holding time, >= 0
  double lookahead_m = 8000.0;   // L of the excess integral, > 0
  // Throws vsl::InputError naming `prefix`.<field> and the value.
  void Validate(const std::string& prefix = "buffer") const;
};

enum class DesignStatus {
  kNoBottleneck,    // x_bn == nullopt: target = vbar
  kOutsideGrid,     // x_bn outside [x_0, x_{n-1}]: target = vbar
  kNoQueue,         // rho(x_bn) <= queue threshold: target = vbar
  kRhoBAboveQueue,  // see BufferStatus above: l_b = 0, target = vbar
  kConverged,       // buffer designed, l_b root found
  kClampedToMax,    // buffer designed with l_b = l_max (no root within the limit)
  kNoExcess,        // preventive: predicted excess E < min_excess_veh: target = vbar
  kOff,             // rho_b = 0, the action "no buffer" (issue 26): target = vbar
  kGuardClosed,     // set by the control pipeline: the site's bound is not positive (issue
                    // 26, SiteGainBound): no buffer, target = vbar
};
enum class DecelStatus { kNone, kNotNeeded, kConverged, kReachesGridStart };
const char* DesignStatusName(DesignStatus s);
const char* DecelStatusName(DecelStatus s);

// Extents and status of one design. Positions in m; all 0 when no buffer.
struct DesignSummary {
  DesignStatus status = DesignStatus::kNoBottleneck;
  DecelStatus decel_status = DecelStatus::kNone;
  bool has_buffer() const {
    return status == DesignStatus::kConverged || status == DesignStatus::kClampedToMax;
  }
  double x_bn_m = 0.0;
  double queue_start_m = 0.0;     // x_q (upstream end of the queue area)
  double buffer_start_m = 0.0;    // x_s = x_bn - l_b
  double buffer_length_m = 0.0;   // l_b
  double buffer_speed_mps = 0.0;  // u_b
  double decel_start_m = 0.0;     // x_s - l_d
  double decel_length_m = 0.0;    // l_d
  double rho_b_veh_per_m = 0.0;
  // Preventive mode (0 in paper mode): E of P2, the meter flow q_meter(u_b) of P4 and the
  // target q_t of P1.
  double excess_veh = 0.0;
  double meter_flow_veh_per_s = 0.0;
  double meter_target_veh_per_s = 0.0;
};

struct TargetDesign {
  std::vector<double> target_speed_mps;  // per grid position
  std::vector<int> max_headway;          // per grid position, 0/1/2
  DesignSummary summary;
};

// The entry point (env and planner). Sizes of grid_x, smoothed_speed and density_on_grid
// must match (n >= 1), grid strictly increasing, values finite; rho_b finite and >= 0
// (0: "off", see the header comment).
// Violations throw vsl::InputError. opts must be valid (call Validate() once).
TargetDesign DesignTargetSpeed(const DesignOptions& opts, const std::vector<double>& grid_x,
                               const std::vector<double>& smoothed_speed,
                               const std::vector<double>& density_on_grid,
                               std::optional<double> x_bn, double rho_b);

// Allocation-free form: writes target_speed[0..n) and max_headway[0..n) (caller-owned)
// and returns the summary. Same checks as above.
DesignSummary DesignTargetSpeed(const DesignOptions& opts, const double* grid_x,
                                const double* smoothed_speed, const double* density_on_grid,
                                std::size_t n, std::optional<double> x_bn, double rho_b,
                                double* target_speed, int* max_headway);

// The site parameters of the guard (issue 26) and of `vsl analyze` that the design itself
// holds: road = the design FD, the AVs' law, q_cap = metered_capacity_veh_per_s, w_min =
// min_target_speed_mps, margin = release_margin; q_drop given (the zone's calibrated
// dropped discharge). Step 4's ramps, the platoon lock and the demand are the caller's.
ControllabilityInput SiteControllability(const DesignOptions& opts, double q_drop_veh_per_s);

// Building blocks (exposed for tests and diagnostics; inputs as for DesignTargetSpeed).
// Upstream end x_q of the queue area ending at x_bn; returns x_bn when rho(x_bn) <= thr.
double QueueStart(const double* grid_x, const double* density, std::size_t n, double x_bn,
                  double threshold);
// M(l) = int_{x_bn - l}^{x_bn} rho(x) dx, exact for the piecewise-linear rho.
double QueueMass(const double* grid_x, const double* density, std::size_t n, double x_bn, double l);

struct BufferLength {
  DesignStatus status = DesignStatus::kConverged;  // kConverged/kRhoBAboveQueue/kClampedToMax
  double length_m = 0.0;
};
// Smallest positive root of g(l) = rho_b l - M(l) on (0, min(l_max, x_bn - x_0)].
BufferLength SolveBufferLength(const double* grid_x, const double* density, std::size_t n,
                               double x_bn, double rho_b, double l_max, double tol_m);

// E = int_{x_bn - l}^{x_bn} max(0, rho(x) - rho_m) dx, exact for the piecewise-linear rho.
double ExcessMass(const double* grid_x, const double* density, std::size_t n, double x_bn, double l,
                  double rho_m);

// Ramp speed u(x) = sqrt(u_b^2 + 2 a_d (x_s - x)) for x <= x_s (u_b for x > x_s).
double RampSpeed(double u_b, double a_d, double x_s, double x);

// The design's backward sweep (DesignTargetSpeed): for i = hi - 2 down to 0,
// u_i = min(u_i, sqrt(u_{i+1}^2 + 2 a_d (x_{i+1} - x_i))), so that the target decelerates at
// most at a_d. Bit for bit the serial sweep; the caps of points whose downstream neighbour
// kept its value are computed ahead, independently of one another.
void CapDeceleration(const double* grid_x, std::size_t hi, double a_d, double* target_speed);

struct DecelLength {
  DecelStatus status = DecelStatus::kNotNeeded;
  double length_m = 0.0;
};
// Fixed point of l_d = (vbar(x_s - l_d)^2 - u_b^2) / (2 a_d), see step 4 above.
DecelLength SolveDecelerationLength(const double* grid_x, const double* smoothed_speed,
                                    std::size_t n, double x_s, double u_b, double a_d,
                                    double tol_m);

}  // namespace vsl::design

#endif  // VSL_SRC_DESIGN_BUFFER_DESIGN_H_
