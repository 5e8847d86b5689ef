// Explicit time stepping of one road: CFL step (sim.cfl), Godunov fluxes with the moving-
// bottleneck reconstruction at AV cells, conservative update, AV ODE, dynamic zones,
// boundaries and counters. AdvanceTo lands exactly on t_end (the last step is shortened).
#ifndef VSL_SRC_MODEL_TIME_STEPPER_H_
#define VSL_SRC_MODEL_TIME_STEPPER_H_

#include <vector>

#include "src/model/road.h"

namespace vsl::model {

// Scratch buffers reused across steps (no allocation in the hot loop).
struct Workspace {
  std::vector<double> face_flux;  // cells + 1
  std::vector<double> demand;     // cells
  std::vector<double> supply;     // cells
};

// Largest stable step: cfl * dx / max|f'| and, with AVs, V dt <= dx.
double StableDt(const RoadModel& m, const RoadData& d);
// One step of length dt (dt <= StableDt).
void Step(const RoadModel& m, RoadData& d, double dt, Workspace& ws);
// Steps until d.t == t_end exactly.
void AdvanceTo(const RoadModel& m, RoadData& d, double t_end, Workspace& ws);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_TIME_STEPPER_H_
