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

#include "src/model/road.h"
#include "src/model/time_stepper.h"

namespace vsl::model {

// Cell holding position y (clamped to [0, cells - 1]).
int AvCell(const RoadModel& m, double y);
// V at the AV: min(max_speed_mps, d.target_speed[cell]) when a profile is set.
double AvMaxSpeed(const RoadData& d, const AvState& av, int cell);

// Step 1: is the flux constraint active for neighbour states rho_l, rho_r?
bool ConstraintActive(double gamma, double rho_max, double alpha, double v, double rho_l,
                      double rho_r);

struct CellReconstruction {
  bool active = false;         // step 1
  bool reconstructed = false;  // active and 0 <= d <= 1
  double rho_hat = 0.0, rho_chk = 0.0, d = 0.0;
  double left_flux = 0.0, right_flux = 0.0;  // valid when reconstructed
  double av_speed = 0.0;
};
// Steps 1-4 for one AV in a cell with speed limit gamma. demand_left: demand offered at the
// cell's left face (D of cell m-1, or the upstream boundary demand); supply_right: supply at
// its right face (S of cell m+1, or the downstream boundary supply).
CellReconstruction ReconstructAvCell(double gamma, double rho_max, double alpha, double v,
                                     double rho_left, double rho_m, double rho_right,
                                     double demand_left, double supply_right, double dx, double dt);

// The AV correction pass of one step: reads ws.demand / ws.supply, overwrites
// ws.face_flux at the faces of reconstructed AV cells and writes ws.av_speed (0 for AVs
// off the road). No allocation once ws is sized for d.avs.
void ApplyMovingBottlenecks(const RoadModel& m, const RoadData& d, double dt,
                            double upstream_demand, double downstream_supply, Workspace& ws);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_MOVING_BOTTLENECK_H_
