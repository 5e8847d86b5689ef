// The solver's hot loops, one instance per instruction-set path (isa.h): the same source,
// step_kernels.inc, compiled by step_kernels.cc once per path with that path's target
// attribute. The public entry points (time_stepper.h, moving_bottleneck.h, dynamic_zone.h)
// run the active path's instance; tests and the benchmark may call an instance directly.
#ifndef VSL_SRC_MODEL_STEP_KERNELS_H_
#define VSL_SRC_MODEL_STEP_KERNELS_H_

#include "src/model/isa.h"
#include "src/model/road.h"
#include "src/model/time_stepper.h"

// Which paths this binary holds: a native build one ("native"); GCC or clang on x86-64
// baseline, avx2 and avx512; anything else the baseline path only.
#if !defined(VSL_NATIVE_BUILD) && defined(__x86_64__) && defined(__GNUC__)
#define VSL_X86_ISA_PATHS 1
#endif

namespace vsl::model {

struct SolverKernels {
  double (*stable_dt)(const RoadModel& m, const RoadData& d);
  void (*step)(const RoadModel& m, RoadData& d, double dt, Workspace& ws);
  void (*advance_to)(const RoadModel& m, RoadData& d, double t_end, Workspace& ws);
  void (*apply_moving_bottlenecks)(const RoadModel& m, const RoadData& d, double dt,
                                   double upstream_demand, double downstream_supply, Workspace& ws);
  void (*apply_dynamic_zones)(const RoadModel& m, RoadData& d);
  // The benchmark's reference (bench_simulator.h): one step of the bare Godunov scheme,
  // uniform gamma, free boundaries, no AVs or counters. flux has n + 1 entries.
  void (*bare_godunov_step)(double* rho, double* demand, double* supply, double* flux, int n,
                            double gamma, double rho_max, double lambda);
};

// The instance of an available path (isa.h); throws std::invalid_argument otherwise.
const SolverKernels& KernelsFor(Isa isa);
// The instance of ActiveIsa().
const SolverKernels& ActiveKernels();

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_STEP_KERNELS_H_
