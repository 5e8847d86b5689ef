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
#ifndef VSL_SRC_DESIGN_BUFFER_DESIGN_H_
#define VSL_SRC_DESIGN_BUFFER_DESIGN_H_

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "src/design/fundamental_diagram.h"

namespace vsl::design {

struct DesignOptions {
  GreenshieldsFd fd;                     // u_b = fd.Speed(rho_b)
  double queue_density_veh_per_m = 0.1;  // queue area threshold, in (0, fd.rho_max)
  double decel_mps2 = 0.5;               // a_d > 0
  double max_buffer_length_m = 3000.0;   // l_max > 0
  double min_target_speed_mps = 2.0;     // >= 0, floor of u_b, < fd.gamma
  double solver_tolerance_m = 1e-3;      // > 0, root tolerance for l_b and l_d
  int gap_in_buffer = 2;                 // each in {0, 1, 2}
  int gap_in_deceleration = 1;
  int gap_elsewhere = 0;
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
};

struct TargetDesign {
  std::vector<double> target_speed_mps;  // per grid position
  std::vector<int> max_headway;          // per grid position, 0/1/2
  DesignSummary summary;
};

// The entry point (env and planner). Sizes of grid_x, smoothed_speed and density_on_grid
// must match (n >= 1), grid strictly increasing, values finite; rho_b finite and > 0.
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

// Ramp speed u(x) = sqrt(u_b^2 + 2 a_d (x_s - x)) for x <= x_s (u_b for x > x_s).
double RampSpeed(double u_b, double a_d, double x_s, double x);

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
