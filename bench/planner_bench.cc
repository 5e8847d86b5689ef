// Google Benchmark: one runtime-planner update (15 km corridor from configs/planner.toml,
// 100 m grid, three lanes, fusion of 60 vehicles x 30 pings, one TorchScript forward).
// Goal: < 5 ms per update. Run from the repository root (reads configs/planner.toml):
//   build/vsl_microbench --benchmark_filter=Planner
#include "src/planner/planner_bench.h"

#include <benchmark/benchmark.h>

#include <string>

#include "src/control/fusion.h"
#include "src/design/kernel_smoothing.h"
#include "src/io/config.h"
#include "src/planner/policy.h"

#ifndef VSL_SOURCE_DIR
#define VSL_SOURCE_DIR "."
#endif

namespace {

using PlannerOptions = vsl::control::ControlOptions;

PlannerOptions ShippedOptions() {
  vsl::io::Config cfg =
      vsl::io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/planner.toml");
  PlannerOptions o = vsl::control::ParseControlOptions(cfg);
  cfg.CheckAllKeysUsed();
  return o;
}

void BM_PlannerUpdate(benchmark::State& state) {
  vsl::planner::TorchPolicy::SetThreads(1);
  const PlannerOptions o = ShippedOptions();
  vsl::planner::BenchInputs in =
      vsl::planner::MakeBenchInputs(o, static_cast<int>(state.range(0)), 30);
  auto planner = vsl::planner::MakeBenchPlanner(o, in);
  vsl::control::Plan plan;
  for (int i = 0; i < 20; ++i) {  // warm up the TorchScript executor
    planner.Update(in, &plan);
    vsl::planner::AdvanceBenchInputs(&in, 60.0);
  }
  for (auto _ : state) {
    planner.Update(in, &plan);
    benchmark::DoNotOptimize(plan.lanes.data());
    state.PauseTiming();
    vsl::planner::AdvanceBenchInputs(&in, 60.0);
    state.ResumeTiming();
  }
  state.counters["pings"] = static_cast<double>(in.pings.size());
}
BENCHMARK(BM_PlannerUpdate)->Arg(0)->Arg(20)->Unit(benchmark::kMicrosecond);

void BM_PlannerFusionOnly(benchmark::State& state) {
  const PlannerOptions o = ShippedOptions();
  const vsl::planner::BenchInputs in = vsl::planner::MakeBenchInputs(o, 20, 30);
  const vsl::design::SpeedProfile seg(in.latest.position_m, in.latest.speed_mps);
  std::vector<vsl::control::FusedLane> lanes;
  for (auto _ : state) {
    vsl::control::FuseLanes(o, seg, in.pings, in.now, &lanes);
    benchmark::DoNotOptimize(lanes.data());
  }
}
BENCHMARK(BM_PlannerFusionOnly)->Unit(benchmark::kMicrosecond);

}  // namespace
