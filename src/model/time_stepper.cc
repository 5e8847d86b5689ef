// Explicit time stepping of one road (DESIGN.md sections 3 and 5): boundary states here;
// the step itself (Godunov fluxes, moving-bottleneck pass, update, AV ODE, counters) is in
// step_kernels.inc, one instance per instruction-set path (isa.h), and the entry points
// below run the active one.
#include "src/model/time_stepper.h"

#include <algorithm>
#include <limits>

#include "src/model/flux.h"
#include "src/model/step_kernels.h"

namespace vsl::model {

double UpstreamDemand(const RoadModel& m, const RoadData& d, double dt) {
  if (m.upstream == UpstreamBoundary::kFree) return Demand(d.gamma[0], m.rho_max, d.rho[0]);
  // A waiting queue discharges at the capacity of the first cell, but never more than it
  // holds plus what arrives during the step.
  if (d.queue_veh > 0.0) {
    return std::min(std::max(Capacity(d.gamma[0], m.rho_max), d.inflow_veh_per_s),
                    d.inflow_veh_per_s + d.queue_veh / dt);
  }
  return d.inflow_veh_per_s;
}

double DownstreamSupply(const RoadModel& m, const RoadData& d) {
  if (m.downstream == DownstreamBoundary::kOpen) return std::numeric_limits<double>::infinity();
  const int l = m.cells - 1;
  return Supply(d.gamma[l], m.rho_max, d.rho[l]);
}

double StableDt(const RoadModel& m, const RoadData& d) { return ActiveKernels().stable_dt(m, d); }

void Step(const RoadModel& m, RoadData& d, double dt, Workspace& ws) {
  ActiveKernels().step(m, d, dt, ws);
}

void AdvanceTo(const RoadModel& m, RoadData& d, double t_end, Workspace& ws) {
  ActiveKernels().advance_to(m, d, t_end, ws);
}

}  // namespace vsl::model
