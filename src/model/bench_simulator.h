// Throughput of the simulator (`vsl bench simulator`): the full RoadBatch (Godunov fluxes,
// moving-bottleneck pass, counters, TBB over roads) and, side by side in the same run, a
// bare Godunov loop (same roads and cells, no AVs, zones or counters, also TBB over roads)
// as the reference for what the hardware allows: the bare loop runs the best instruction-
// set path of this CPU (isa.h), whichever path the batch is forced to.
#ifndef VSL_SRC_MODEL_BENCH_SIMULATOR_H_
#define VSL_SRC_MODEL_BENCH_SIMULATOR_H_

#include <cstdint>
#include <string>

namespace vsl::model {

struct SimBenchOptions {
  int envs = 64;            // roads in the batch
  int cells = 512;          // cells per road (3 km road)
  int avs = 0;              // AVs per road, spread along it
  double seconds = 60;      // simulated horizon per repetition
  int threads = 0;          // 0 = all cores
  double min_wall_s = 0.5;  // repeat the horizon until at least this much wall time
  std::string isa;          // instruction-set path of the batch (isa.h); "" = the active one
  void Validate() const;    // throws vsl::InputError naming the option
};

struct SimBenchResult {
  double cell_updates_per_s = 0.0;       // full RoadBatch
  double bare_cell_updates_per_s = 0.0;  // bare Godunov loop
  int64_t cell_updates = 0;              // cells * steps summed over roads and repetitions
  int64_t bare_cell_updates = 0;
  double wall_s = 0.0;
  double bare_wall_s = 0.0;
  int repetitions = 0;
  int bare_repetitions = 0;
  double checksum = 0.0;  // final mass over all roads (keeps the work observable)
  std::string isa;        // path the batch ran (isa.h)
  std::string bare_isa;   // path the bare loop ran: always the best one this CPU has
};

SimBenchResult BenchSimulator(const SimBenchOptions& options);

// `vsl bench simulator`'s report: the key=value lines (cell_updates_per_s=,
// bare_cell_updates_per_s=, isa=, bare_isa=) and one "# simulator: ..." line with the
// workload and hw_threads (the machine context).
std::string FormatSimBench(const SimBenchOptions& o, const SimBenchResult& r, unsigned hw_threads);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_BENCH_SIMULATOR_H_
