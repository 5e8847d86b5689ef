// Moving bottlenecks (AVs) in the finite-volume scheme: the conservative reconstruction
// scheme of Chalons, Delle Monache & Goatin, "A conservative scheme for non-classical
// solutions to a strongly coupled PDE-ODE problem", Interfaces and Free Boundaries 19
// (2017), as sketched in ../shared/notes/moving_bottleneck_scheme.md, for the paper's
// constraint f(rho) - y' rho <= F_alpha (eq. E:main, F_alpha).
//
// For the AV in cell m with maximal speed V (< gamma_m):
//  1. the constraint is active when the classical Riemann solution between rho_{m-1} and
//     rho_{m+1}, sampled at x/t = V, violates f(r) - V r <= F_alpha (paper, Definition
//     "Riemann Solution", case 1);
//  2. cell m is reconstructed as rho_hat on [x_{m-1/2}, x_{m-1/2} + d dx) and rho_chk on
//     the rest, d = (rho_m - rho_chk) / (rho_hat - rho_chk), used when 0 <= d <= 1 (else
//     the plain Godunov fluxes are kept for this step);
//  3. left face: G(rho_{m-1}, rho_hat); right face, time-averaged over the step while the
//     jump (speed V) reaches it after dt_r = (1 - d) dx / V:
//       F_{m+1/2} = [min(dt_r, dt) G(rho_chk, rho_{m+1}) + max(dt - dt_r, 0) f(rho_hat)] / dt
//     (f(rho_hat) capped by the supply of cell m+1 when gamma jumps there);
//  4. the AV moves at V when reconstructed, else at min(V, v(gamma_m, rho_m)).
// Every face still carries a single flux, so vehicles are conserved to round-off.
//
// Several AVs in one cell: the cell holds at most one reconstructed jump. Among the AVs in
// the cell whose reconstruction applies, the most restrictive one (lowest flux f(rho_hat)
// through its non-classical shock; ties: the downstream-most, then the lower index)
// reconstructs and moves at its V; the others move at min(V_i, v(gamma_m, rho_m)).
// When AVs in neighbouring cells both prescribe the flux of their common face, the
// smaller (more restrictive) flux is used.
#ifndef VSL_SRC_MODEL_MOVING_BOTTLENECK_H_
#define VSL_SRC_MODEL_MOVING_BOTTLENECK_H_

#include <algorithm>
#include <cmath>
#include <limits>

#include "src/model/av_shock.h"
#include "src/model/flux.h"
#include "src/model/riemann.h"
#include "src/model/road.h"
#include "src/model/time_stepper.h"

namespace vsl::model {

// Cell holding position y (clamped to [0, cells - 1]).
inline int AvCell(const RoadModel& m, double y) {
  const int j = static_cast<int>(std::floor(y / m.dx));
  return std::clamp(j, 0, m.cells - 1);
}
// V at the AV: min(max_speed_mps, d.target_speed[cell]) when a profile is set.
inline double AvMaxSpeed(const RoadData& d, const AvState& av, int cell) {
  double v = av.max_speed_mps;
  if (!d.target_speed.empty()) v = std::min(v, d.target_speed[cell]);
  return std::max(v, 0.0);  // a negative target means "stop", not "reverse"
}

// Step 1: is the flux constraint active for neighbour states rho_l, rho_r? An AV at or
// above the speed limit constrains nothing. Branch-free (see ReconstructAvCell).
inline bool ConstraintActive(const AvShock& s, double rho_max, double rho_l, double rho_r) {
  const double r = SampleClassicalRiemann(s.gamma, rho_max, rho_l, rho_r, s.v);
  const bool violated = Flux(s.gamma, rho_max, r) - s.v * r > s.f_alpha;
  return (s.v < s.gamma) & violated;
}
inline bool ConstraintActive(double gamma, double rho_max, double alpha, double v, double rho_l,
                             double rho_r) {
  return ConstraintActive(MakeAvShock(gamma, rho_max, alpha, v), rho_max, rho_l, rho_r);
}

struct CellReconstruction {
  bool active = false;                           // step 1
  bool reconstructed = false;                    // active and 0 <= d <= 1
  double rho_hat = 0.0, rho_chk = 0.0, d = 0.0;  // valid when active
  double left_flux = 0.0, right_flux = 0.0;      // valid when reconstructed
  double av_speed = 0.0;
};
// Steps 1-4 for one AV (shock states s) in a cell with density rho_m; speed_m = v(gamma,
// rho_m). demand_left: demand offered at the cell's left face (D of cell m-1, or the
// upstream boundary demand); supply_right: supply at its right face (S of cell m+1, or the
// downstream boundary supply).
// Branch-free: every quantity (and every comparison, which the compiler does not speculate
// because it may trap on NaN) is computed and the results are selected, so that the pass
// over the AVs has no unpredictable branch and the divisions of consecutive AVs overlap; a
// selected value is the same number as with branches.
inline CellReconstruction ReconstructAvCell(const AvShock& s, double rho_max, double speed_m,
                                            double rho_left, double rho_m, double rho_right,
                                            double demand_left, double supply_right, double dx,
                                            double dt) {
  const bool active = ConstraintActive(s, rho_max, rho_left, rho_right);
  const double v = std::max(s.v, 0.0);
  const double d = (rho_m - s.rho_chk) / (s.rho_hat - s.rho_chk);
  const bool reconstructed = active & (d >= 0.0) & (d <= 1.0);
  const double g_chk = std::min(s.demand_chk, supply_right);
  const double f_hat = std::min(s.flux_hat, supply_right);
  // Time until the jump reaches the right face (never for an AV at rest).
  const double reach = (1.0 - d) * dx / v;
  const double dt_r = v > 0.0 ? reach : std::numeric_limits<double>::infinity();
  const double mixed = (dt_r * g_chk + (dt - dt_r) * f_hat) / dt;
  const double right = dt_r >= dt ? g_chk : mixed;
  const double left = std::min(demand_left, s.supply_hat);
  const double free_speed = std::min(s.v, speed_m);
  CellReconstruction c;
  c.active = active;
  c.reconstructed = reconstructed;
  c.rho_hat = active ? s.rho_hat : 0.0;
  c.rho_chk = active ? s.rho_chk : 0.0;
  c.d = active ? d : 0.0;
  c.left_flux = reconstructed ? left : 0.0;
  c.right_flux = reconstructed ? right : 0.0;
  c.av_speed = reconstructed ? v : free_speed;
  return c;
}
// The same for one AV with speed limit gamma, capacity reduction alpha and maximal speed v.
inline CellReconstruction ReconstructAvCell(double gamma, double rho_max, double alpha, double v,
                                            double rho_left, double rho_m, double rho_right,
                                            double demand_left, double supply_right, double dx,
                                            double dt) {
  return ReconstructAvCell(MakeAvShock(gamma, rho_max, alpha, v), rho_max,
                           Speed(gamma, rho_max, rho_m), rho_left, rho_m, rho_right, demand_left,
                           supply_right, dx, dt);
}

// The AV correction pass of one step: reads d.rho and d.gamma (the demand and supply at
// the faces of AV cells) and upstream_demand / downstream_supply at the road's ends,
// overwrites ws.face_flux at the faces of reconstructed AV cells and writes ws.av_speed
// (0 for AVs off the road). No allocation once ws is sized for d.avs. Runs the active
// instruction-set path (step_kernels.inc).
void ApplyMovingBottlenecks(const RoadModel& m, const RoadData& d, double dt,
                            double upstream_demand, double downstream_supply, Workspace& ws);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_MOVING_BOTTLENECK_H_
