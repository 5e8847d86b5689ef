// Explicit time stepping of one road: CFL step (sim.cfl), Godunov fluxes with the moving-
// bottleneck reconstruction at AV cells, conservative update, AV ODE, dynamic zones,
// boundaries and counters. AdvanceTo lands exactly on t_end (the last step is shortened).
#ifndef VSL_SRC_MODEL_TIME_STEPPER_H_
#define VSL_SRC_MODEL_TIME_STEPPER_H_

#include <vector>

#include "src/model/av_shock.h"
#include "src/model/road.h"

namespace vsl::model {

// The moving-bottleneck pass's per-AV columns, in cell order (step_kernels.inc): its
// gathered inputs and the reconstruction of each AV, so that the reconstruction runs as
// one loop over contiguous arrays that vectorizes across AVs. One buffer, so that sizing
// it for a step is one resize.
struct MovingBottleneckScratch {
  enum Column {
    kGamma,
    kV,
    kAlpha,
    kPosition,
    kRhoL,
    kRhoM,
    kRhoR,
    kDemandL,
    kSupplyR,  // inputs
    kFluxHat,
    kReconstructed,
    kLeft,
    kRight,
    kRecSpeed,
    kFreeSpeed,  // outputs
    kColumns
  };
  std::vector<double> data;
  std::size_t rows = 0;
  void Resize(int n) {
    rows = static_cast<std::size_t>(n);
    data.resize(kColumns * rows);
  }
  double* col(Column c) { return data.data() + c * rows; }
};

// Scratch buffers reused across steps (no allocation in the hot loop).
struct Workspace {
  std::vector<double> face_flux;  // cells + 1
  // Moving-bottleneck correction pass (moving_bottleneck.h, step_kernels.inc); sized to
  // the AV count.
  std::vector<double> av_speed;   // per AV: dy/dt used this step
  std::vector<int> av_cell;       // per AV: cell index (AVs out of cell order only)
  std::vector<int> av_order;      // AV indices sorted by cell
  std::vector<int> av_row_cell;   // per row of av_order: the AV's cell
  std::vector<AvShock> av_shock;  // per AV: one-lane law shock, kept while (gamma, s, T, V) hold
  MovingBottleneckScratch mb;     // per AV in cell order: the pass's columns
  int reconstructed_cells = 0;    // cells the last step reconstructed (a diagnostic)
};

// Largest stable step: cfl * dx / max|f'| and, with AVs, V dt <= dx.
double StableDt(const RoadModel& m, const RoadData& d);
// One step of length dt (dt <= StableDt).
void Step(const RoadModel& m, RoadData& d, double dt, Workspace& ws);
// Steps until d.t == t_end exactly.
void AdvanceTo(const RoadModel& m, RoadData& d, double t_end, Workspace& ws);

// Boundary states (DESIGN.md section 5) for a step of length dt: the demand offered at
// face 0 (free: ghost = first cell; inflow: d.inflow_veh_per_s plus queue discharge) and
// the supply offered at face cells (free: ghost = last cell; open: unbounded).
double UpstreamDemand(const RoadModel& m, const RoadData& d, double dt);
double DownstreamSupply(const RoadModel& m, const RoadData& d);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_TIME_STEPPER_H_
