// Calibration of the PDE's laws from the microsimulation (issue 16; `vsl calibrate`): fits
// to SUMO's Edie cells (edie.h; the /edie and /av_frame records of `vsl microsim`, output.h).
//
//  1. Fundamental diagram, Greenshields (Greenshields, "A study of traffic capacity", HRB
//     Proc. 14, 1935; the PDE's flux f(rho) = gamma rho (1 - rho / rho_max), DESIGN.md
//     section 3): linear least squares of the cell flows on q = a rho - c rho^2 (no
//     intercept: q(0) = 0), gamma = a, rho_max = a / c, over the corridor cells away from
//     the corridor's entrance and from the zone (FitCellSelection). All lanes; per lane is
//     rho_max / lanes.
//  2. The zone (the weaving area of zone_law.h): per time bin, the flow of the first cell
//     downstream of the zone (the bottleneck discharge; ramp exits are not on it) and the
//     zone's Edie speed. A bin is congested when that speed is below
//     congested_speed_fraction x the speed limit. Capacity: the largest mean discharge over
//     capacity_window_bins consecutive free bins (the maximum sustained flow before
//     breakdown); dropped discharge: the mean discharge over the congested bins.
//     The PDE's dynamic-zone law (src/model/dynamic_zone.h) is then chosen to reproduce both
//     on the fitted FD: full density rho_max / 2 (configs/default.toml's convention), the
//     congested limit from q_drop = gamma_z(rho_max / 2) rho_max / 4, i.e.
//     congested_speed_limit = 4 q_drop / rho_max, and the onset density by bisection such
//     that model::ComputeDynamicZoneCapacity's metered capacity equals the measured capacity
//     (when onset 0 still carries more, onset 0 and the full density bisected instead, below
//     rho_max / 2: q_drop then still holds, gamma_z is flat beyond full density).
//  3. One lane: the AV law. Nobody passes, so the flow behind an AV at speed w is the
//     car-following equilibrium q = w / (s0 + l + w T): the spacing h = 1 / rho of the cell
//     right behind the AV is h = (s0 + l) + T w. Least squares of h on w over the probe cells
//     (av.probe_speeds_mps) whose vehicles drive at the AV's speed (|v - w| <=
//     follow_speed_tolerance, so the platoon is car-following, not catching up) and whose
//     next cell upstream is as slow and at least 0.9x as dense (the platoon fills the cell).
//  4. Several lanes: alpha. The PDE bounds the flow past an AV at w by
//     F_alpha(w) = alpha rho_max (gamma - w)^2 / (4 gamma) (src/model/flux.h); the measured
//     alpha is the flow past the AV in the cell ahead of it (AvFrameCell relative flow),
//     divided by F_1(w) on the fitted FD, over the probe bins where the AV holds traffic up
//     (the cell behind is denser than active_density_ratio x the cell ahead).
//  5. Waves: stop-and-go cycles per location on the speed map upstream of the zone (a cycle:
//     the speed falls below wave_low_fraction x the limit after having been above
//     wave_high_fraction x the limit since the last fall).
#ifndef VSL_SRC_MICROSIM_CALIBRATION_H_
#define VSL_SRC_MICROSIM_CALIBRATION_H_

#include <cstddef>
#include <string>
#include <vector>

#include "src/microsim/microsim.h"
#include "src/microsim/output.h"
#include "src/microsim/scenario.h"
#include "src/microsim/zone_law.h"

namespace vsl::microsim {

struct CalibrationOptions {
  double skip_entrance_m = 1000.0;  // corridor cells nearer the entrance are left out
  double zone_margin_m = 200.0;     // ... and cells this close to the zone
  double congested_speed_fraction = 0.5;
  int capacity_window_bins = 5;  // 5 x 60 s: the maximum sustained flow
  double follow_speed_tolerance_mps = 0.5;
  double max_probe_speed_fraction = 0.6;  // AV law: probes slower than this x the limit
  double active_density_ratio = 1.5;
  double wave_low_fraction = 0.2, wave_high_fraction = 0.5;
  void Validate() const;  // std::invalid_argument naming the field
};

struct FdFit {
  double gamma_mps = 0.0;
  double rho_max_veh_per_m = 0.0;  // all lanes
  std::size_t cells = 0;
  double rmse_veh_per_s = 0.0;  // of the flow
  double r2 = 0.0;              // of the flow
  double capacity_veh_per_s() const { return gamma_mps * rho_max_veh_per_m / 4.0; }
};
// Least squares of q = a rho - c rho^2 (weights 1). std::invalid_argument when fewer than 3
// cells or the fit is not a concave parabola with a > 0 and a jam density a / c within 10x
// the densest cell (free-flow cells alone give c ~ 0: no jam density).
FdFit FitGreenshields(const std::vector<double>& density, const std::vector<double>& flow);

// The same parabola with its jam density fixed (the humans' IDM jam density lanes / (s0 + l)
// for the authors' zone law, whose `none` runs are all free flow: their cells sit on one
// point of the free branch and hold no information on rho_max): one-parameter least squares
// gamma = sum q g / sum g^2, g = rho (1 - rho / rho_max). std::invalid_argument when fewer
// than 1 cell, rho_max <= 0, or gamma <= 0.
FdFit FitGreenshieldsAtJam(const std::vector<double>& density, const std::vector<double>& flow,
                           double rho_max_veh_per_m);

// The authors' zone law V_BN = c v_e(k) (zone_law.h "idm_equilibrium") as the PDE's
// tabulated dynamic-zone law (src/model/road.h DynamicZoneLaw; docs/theory.md, "The authors'
// zone law in the PDE"). The PDE's zone flux at a uniform density rho (all lanes) is
// gamma_z rho (1 - rho / rho_max); it equals SUMO's static zone flux rho c v_e(rho / lanes)
// when
//   gamma_z(rho) = c v_e(rho / lanes) / (1 - rho / rho_max),
// i.e. the PDE's speed gamma_z (1 - rho / rho_max) is V_BN itself. With rho_max the IDM jam
// density lanes / (s0 + l) (FitGreenshieldsAtJam) gamma_z stays finite up to the jam: near
// it s_e(v) - s0 = v T + O(v^delta), so gamma_z -> c (s0 + l) / T. The table holds `points`
// densities evenly spaced on [0, rho_max] (the last point takes that limit), capped at
// speed_limit_mps (the zone's limit, the solver's CFL bound).
struct ZoneTable {
  std::vector<double> density_veh_per_m, speed_mps;  // all lanes
  int capped_points = 0;                             // points where the cap bit
  // Over a scan 16 x finer than the table on [0, rho_max]: the largest |PDE flux - SUMO
  // flux| (veh/s, all lanes) and its density; SUMO's static flux peak there.
  double max_flux_error_veh_per_s = 0.0, max_error_density_veh_per_m = 0.0;
  double peak_flux_veh_per_s = 0.0;
};
ZoneTable TabulateAuthorsZoneLaw(const ZoneLaw& law, double rho_max_veh_per_m,
                                 double speed_limit_mps, int points = 121);

struct ZoneFit {
  double capacity_veh_per_s = 0.0;           // measured
  double dropped_discharge_veh_per_s = 0.0;  // measured (0 when no bin is congested)
  std::size_t free_bins = 0, congested_bins = 0;
  // The PDE law reproducing them on the fitted FD (all lanes).
  double onset_density_veh_per_m = 0.0, full_density_veh_per_m = 0.0;
  double congested_speed_limit_mps = 0.0;
  double law_metered_capacity_veh_per_s = 0.0, law_overloaded_discharge_veh_per_s = 0.0;
};
// discharge[t], zone_speed[t] per time bin (NaN: no data, skipped).
ZoneFit FitZone(const std::vector<double>& discharge, const std::vector<double>& zone_speed,
                double speed_limit_mps, const FdFit& fd, const CalibrationOptions& o);

struct AvLawFit {
  double jam_spacing_m = 0.0;   // s0 + l
  double time_headway_s = 0.0;  // T
  std::size_t cells = 0;
  double rmse_m = 0.0;                              // of the spacing
  double min_speed_mps = 0.0, max_speed_mps = 0.0;  // range of the AV speeds fitted
  // Passing flow behind an AV at w: w / (s0 + l + w T).
  double FlowBehind(double w) const { return w / (jam_spacing_m + w * time_headway_s); }
};
// Least squares of h = s + T w. std::invalid_argument with fewer than 3 cells or fewer than
// 2 distinct speeds.
AvLawFit FitAvLaw(const std::vector<double>& av_speed, const std::vector<double>& spacing);

struct AlphaFit {
  std::vector<double> probe_speed_mps, alpha, alpha_std;  // per probe target
  std::vector<std::size_t> bins;
  double alpha_mean = 0.0;  // over all bins
  std::size_t total_bins = 0;
};

struct WaveStats {
  double cycles_per_location = 0.0;  // mean over the locations upstream of the zone
  double max_cycles = 0.0;
  std::size_t locations = 0;
};
WaveStats CountWaves(const CellGrid& speed_map, double x0_m, double x1_m, double speed_limit_mps,
                     const CalibrationOptions& o);

// The cells of `edie` the FD fit uses (FitCellSelection): occupied, x in
// [skip_entrance, zone.start - margin] or [zone.end + margin, length - cell].
void SelectFdCells(const CellGrid& edie, const MicrosimOptions& sim, const CalibrationOptions& o,
                   std::vector<double>* density, std::vector<double>* flow);
// Per time bin: discharge (flow of the cell holding zone.end + dx / 2) and the zone's Edie
// speed (sum q / sum k over the zone's cells).
void ZoneSeriesFromCells(const CellGrid& edie, const MicrosimOptions& sim,
                         std::vector<double>* discharge, std::vector<double>* zone_speed);
// AV-law samples from probe cells: (w, h) of the cell right behind each probe AV.
void SelectAvLawCells(const std::vector<AvFrameCell>& cells, const MicrosimOptions& sim,
                      const CalibrationOptions& o, std::vector<double>* av_speed,
                      std::vector<double>* spacing);
// Alpha per probe target from probe cells on the fitted FD.
AlphaFit MeasureAlpha(const std::vector<AvFrameCell>& cells, const MicrosimOptions& sim,
                      const FdFit& fd, const CalibrationOptions& o);

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_CALIBRATION_H_
