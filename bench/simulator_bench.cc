// Google Benchmark micro-benchmarks of one road step (src/model/time_stepper.h): plain
// Godunov, with AVs (moving-bottleneck pass) and with a dynamic zone, on every
// instruction-set path this CPU runs (src/model/isa.h; the path is the last argument,
// in AvailableIsas() order). Reports cells/s.
#include <benchmark/benchmark.h>

#include <tuple>
#include <vector>

#include "src/model/isa.h"
#include "src/model/road.h"
#include "src/model/step_kernels.h"
#include "src/model/time_stepper.h"

namespace {

using vsl::model::AvState;
using vsl::model::BuildRoadModel;
using vsl::model::InitRoadData;
using vsl::model::RoadData;
using vsl::model::RoadModel;
using vsl::model::RoadSpec;
using vsl::model::Workspace;

void BM_Step(benchmark::State& state) {
  RoadSpec spec;
  spec.cells = static_cast<int>(state.range(0));
  const int avs = static_cast<int>(state.range(1));
  if (state.range(2)) {
    vsl::model::ZoneSpec z;
    z.start_m = 2000;
    z.end_m = 2600;
    z.speed_limit_mps = 30;
    z.dynamic = true;
    z.law = {0.05, 0.25, 10.0, {}, {}};
    spec.zones = {z};
  }
  const vsl::model::SolverKernels& kernels =
      vsl::model::KernelsFor(vsl::model::AvailableIsas().at(state.range(3)));
  state.SetLabel(vsl::model::IsaName(vsl::model::AvailableIsas().at(state.range(3))));
  const RoadModel m = BuildRoadModel(spec);
  std::vector<double> rho(m.cells);
  for (int j = 0; j < m.cells; ++j) rho[j] = 0.05 + 0.3 * ((j * 37) % 100) / 100.0;
  const RoadData init = InitRoadData(m, rho);
  RoadData d = init;
  Workspace ws;
  const double dt = vsl::model::StableDt(m, d);
  int64_t n = 0;
  for (auto _ : state) {
    if (n % 1000 == 0) {
      state.PauseTiming();
      d = init;
      for (int k = 0; k < avs; ++k) {
        AvState av;
        av.position_m = m.length_m * (k + 0.5) / (avs + 1);
        av.max_speed_mps = 8.0 + 4.0 * (k % 3);
        d.avs.push_back(av);
      }
      state.ResumeTiming();
    }
    kernels.step(m, d, dt, ws);
    benchmark::DoNotOptimize(d.rho.data());
    ++n;
  }
  state.SetItemsProcessed(state.iterations() * m.cells);
}
void StepArgs(benchmark::internal::Benchmark* b) {
  b->ArgNames({"cells", "avs", "dynamic_zone", "isa"});
  const int paths = static_cast<int>(vsl::model::AvailableIsas().size());
  for (int isa = 0; isa < paths; ++isa) {
    for (auto [cells, avs, zone] : {std::tuple{512, 0, 0}, {512, 4, 0}, {512, 16, 0},
                                    {512, 0, 1}, {4096, 0, 0}}) {
      b->Args({cells, avs, zone, isa});
    }
  }
}
BENCHMARK(BM_Step)->Apply(StepArgs);

}  // namespace

BENCHMARK_MAIN();
