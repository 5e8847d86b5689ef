// Simulator throughput benchmark; see bench_simulator.h. The bare loop is the textbook
// Godunov scheme for LWR with Greenshields flux in demand/supply form (Lebacque 1996).
#include "src/model/bench_simulator.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <vector>

#include "src/model/isa.h"
#include "src/model/road_batch.h"
#include "src/model/step_kernels.h"
#include "src/util/input_error.h"
#include "src/util/str_printf.h"

namespace vsl::model {
namespace {

constexpr double kLength = 3000.0;
constexpr double kGamma = 30.0;
constexpr double kRhoMax = 0.4;
constexpr double kCfl = 0.9;

// Deterministic "random-ish" initial densities (a small LCG per road).
std::vector<double> InitialDensity(int road, int cells) {
  uint64_t s = 0x9E3779B97F4A7C15ull * (road + 1);
  std::vector<double> rho(cells);
  double level = 0.1;
  for (int j = 0; j < cells; ++j) {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    if (j % 32 == 0) level = 0.05 + 0.3 * static_cast<double>(s >> 11) * 0x1.0p-53;
    rho[j] = level;
  }
  return rho;
}

template <typename F>
void Run(int threads, const F& body) {
  if (threads > 0) {
    tbb::task_arena arena(threads);
    arena.execute(body);
  } else {
    body();
  }
}

// Restores the solver's path when the benchmark forced another one.
class ScopedIsa {
 public:
  explicit ScopedIsa(const std::string& isa) : saved_(ActiveIsa()) {
    if (!isa.empty()) SetActiveIsa(ParseIsa(isa, "bench.isa"), "bench.isa");
  }
  ~ScopedIsa() { SetActiveIsa(saved_, "bench.isa"); }
  ScopedIsa(const ScopedIsa&) = delete;
  ScopedIsa& operator=(const ScopedIsa&) = delete;

 private:
  Isa saved_;
};

}  // namespace

void SimBenchOptions::Validate() const {
  if (envs < 1) throw InputError("bench.envs: value " + std::to_string(envs) + " must be >= 1");
  if (cells < 2) {
    throw InputError("bench.cells: value " + std::to_string(cells) + " must be >= 2");
  }
  if (avs < 0) throw InputError("bench.avs: value " + std::to_string(avs) + " must be >= 0");
  if (!(seconds > 0.0)) {
    throw InputError("bench.seconds: value " + std::to_string(seconds) + " must be > 0");
  }
  if (threads < 0) {
    throw InputError("bench.threads: value " + std::to_string(threads) + " must be >= 0");
  }
  if (!isa.empty() && !IsaAvailable(ParseIsa(isa, "bench.isa"))) {
    throw InputError("bench.isa: value '" + isa + "': this CPU or binary has no such path " +
                     "(available: " + AvailableIsaList() + ")");
  }
}

SimBenchResult BenchSimulator(const SimBenchOptions& o) {
  o.Validate();
  using Clock = std::chrono::steady_clock;
  const ScopedIsa scoped_isa(o.isa);
  SimBenchResult res;
  res.isa = IsaName(ActiveIsa());
  // The reference is what this machine allows: the bare loop always runs the best path.
  const Isa bare_isa = BestIsa();
  res.bare_isa = IsaName(bare_isa);
  const auto bare_step = KernelsFor(bare_isa).bare_godunov_step;
  RoadSpec spec;
  spec.length_m = kLength;
  spec.cells = o.cells;
  spec.rho_max_veh_per_m = kRhoMax;
  spec.speed_limit_mps = kGamma;
  spec.cfl = kCfl;
  const RoadModel model = BuildRoadModel(spec);
  std::vector<RoadData> init;
  for (int i = 0; i < o.envs; ++i) {
    RoadData d = InitRoadData(model, InitialDensity(i, o.cells));
    for (int k = 0; k < o.avs; ++k) {
      AvState av;
      av.position_m = kLength * (k + 0.5) / (o.avs + 1);
      av.max_speed_mps = 8.0 + 4.0 * (k % 3);
      av.alpha = 0.6;
      av.id = k;
      d.avs.push_back(av);
    }
    init.push_back(std::move(d));
  }

  // Full RoadBatch and bare loop alternate, one repetition each, so that both see the same
  // machine (other load, clock changes) and the comparison is side by side.
  const double dt = kCfl * model.dx / kGamma;
  const int64_t steps = static_cast<int64_t>(std::ceil(o.seconds / dt - 1e-12));
  double full_s = 0.0;
  double bare_s = 0.0;
  RoadBatch batch(std::vector<RoadModel>(o.envs, model), init);
  std::vector<std::vector<double>> rho(o.envs);
  while (res.repetitions == 0 || full_s < o.min_wall_s || bare_s < o.min_wall_s) {
    {
      // Reset in place: copy-assignment reuses the vectors' storage, so the timed region
      // holds no allocation (the batch's workspaces persist as in an environment).
      for (int i = 0; i < o.envs; ++i) batch.data(i) = init[i];
      const auto t0 = Clock::now();
      batch.AdvanceTo(o.seconds, o.threads);
      full_s += std::chrono::duration<double>(Clock::now() - t0).count();
      for (int i = 0; i < batch.size(); ++i) {
        res.cell_updates += static_cast<int64_t>(o.cells) * batch.data(i).steps;
        if (res.repetitions == 0) res.checksum += batch.data(i).Mass(model.dx);
      }
      ++res.repetitions;
    }
    {
      // Bare Godunov loop on the same initial data: one road at a time per task.
      for (int i = 0; i < o.envs; ++i) rho[i] = init[i].rho;
      const auto t0 = Clock::now();
      Run(o.threads, [&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, o.envs, 1),
                          [&](const tbb::blocked_range<int>& r) {
                            std::vector<double> flux(o.cells + 1), dem(o.cells), sup(o.cells);
                            for (int i = r.begin(); i < r.end(); ++i) {
                              double t = 0.0;
                              for (int64_t s = 0; s < steps; ++s) {
                                const double h = std::min(dt, o.seconds - t);
                                bare_step(rho[i].data(), dem.data(), sup.data(), flux.data(),
                                          o.cells, kGamma, kRhoMax, h / model.dx);
                                t += h;
                              }
                            }
                          });
      });
      bare_s += std::chrono::duration<double>(Clock::now() - t0).count();
      res.bare_cell_updates += static_cast<int64_t>(o.cells) * steps * o.envs;
      ++res.bare_repetitions;
    }
  }
  res.wall_s = full_s;
  res.bare_wall_s = bare_s;
  res.cell_updates_per_s = res.cell_updates / full_s;
  res.bare_cell_updates_per_s = res.bare_cell_updates / bare_s;
  return res;
}

std::string FormatSimBench(const SimBenchOptions& o, const SimBenchResult& r, unsigned hw) {
  return util::StrPrintf("cell_updates_per_s=%.6g\n", r.cell_updates_per_s) +
         util::StrPrintf("bare_cell_updates_per_s=%.6g\n", r.bare_cell_updates_per_s) +
         util::StrPrintf("isa=%s\n", r.isa.c_str()) +
         util::StrPrintf("bare_isa=%s\n", r.bare_isa.c_str()) +
         util::StrPrintf(
             "# simulator: %d roads x %d cells, %d AVs/road, %.0f s simulated, %u hw threads, "
             "%s path: %.3g cell updates/s (bare Godunov loop, %s path, %.3g; ratio %.2f)\n",
             o.envs, o.cells, o.avs, o.seconds, hw, r.isa.c_str(), r.cell_updates_per_s,
             r.bare_isa.c_str(), r.bare_cell_updates_per_s,
             r.cell_updates_per_s / r.bare_cell_updates_per_s);
}

}  // namespace vsl::model
