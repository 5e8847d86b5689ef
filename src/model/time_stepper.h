// Explicit time stepping of one road: CFL step (sim.cfl), Godunov fluxes with the moving-
// bottleneck reconstruction at AV cells, conservative update, AV ODE, dynamic zones,
// boundaries and counters. AdvanceTo lands exactly on t_end (the last step is shortened).
#ifndef VSL_SRC_MODEL_TIME_STEPPER_H_
#define VSL_SRC_MODEL_TIME_STEPPER_H_

#include <vector>

#include "src/model/av_shock.h"
#include "src/model/road.h"

namespace vsl::model {

// The AVs on the road as rows (structure of arrays) while the kernels step them
// (step_kernels.inc): loaded from RoadData::avs when a step or an AdvanceTo starts, kept in
// (cell, AV index) order from step to step (AVs rarely pass one another, so the order
// usually holds and a sort is rare), and written back when it ends. index is the AV's
// index in RoadData::avs.
struct AvRows {
  std::vector<int> index;
  std::vector<double> position, max_speed, alpha, speed;
  bool all_alpha = true;  // every row's law is AvLaw::kAlpha
  std::size_t size() const { return index.size(); }
  // Every column to n rows (shrinking keeps the capacity: no allocation in later steps).
  void Resize(std::size_t n) {
    index.resize(n);
    position.resize(n);
    max_speed.resize(n);
    alpha.resize(n);
    speed.resize(n);
  }
};

// The moving-bottleneck pass's per-row columns, in cell order (step_kernels.inc): its
// gathered inputs and the reconstruction of each AV, so that the reconstruction runs as
// one loop over contiguous arrays that vectorizes across AVs. One buffer, so that sizing
// it for a step is one resize.
struct MovingBottleneckScratch {
  enum Column {
    kGamma,
    kV,
    kAlpha,  // the one-lane law's alpha_cf(V); unused when every AV has the alpha law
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
    kFreeSpeed,  // outputs (kFreeSpeed then holds each row's speed)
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
  // Moving-bottleneck correction pass (moving_bottleneck.h, step_kernels.inc).
  AvRows rows;                     // the AVs on the road, in cell order
  std::vector<int> row_cell;       // per row: its cell
  std::vector<int> reconstructed;  // rows whose reconstruction applies, in row order
  std::vector<int> perm;           // the rows' (cell, index) order when a sort is needed
  std::vector<double> sort_tmp;    // a column being permuted
  std::vector<int> sort_tmp_int;
  std::vector<AvShock> av_shock;  // per AV: one-lane law shock, kept while (gamma, s, T, V) hold
  MovingBottleneckScratch mb;     // per row: the pass's columns
  std::vector<double> av_speed;   // per AV: dy/dt of the pass (ApplyMovingBottlenecks only)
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
