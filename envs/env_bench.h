// Environment throughput for `vsl bench env` (not a test: speed is measured, not asserted).
#ifndef VSL_ENVS_ENV_BENCH_H_
#define VSL_ENVS_ENV_BENCH_H_

#include <cstdint>
#include <string>

#include "src/io/config.h"

namespace vsl::envs {

struct EnvBenchResult {
  double env_steps_per_s = 0.0;
  // The bare solver (the benchmark's bare Godunov loop, model::SolverKernels, on the best
  // instruction-set path) doing an env step's solver work: solver_steps_per_env_step steps
  // of `cells` cells per env, no AVs, zones, counters or control pipeline; timed in rounds
  // interleaved with the env's, on the same thread count.
  double bare_env_steps_per_s = 0.0;
  int cells = 0;
  int solver_steps_per_env_step = 0;  // substeps x ceil(substep / (cfl dx / max gamma))
  int64_t env_steps = 0;              // steps x num_envs
  double wall_s = 0.0, bare_wall_s = 0.0;
  std::string bare_isa;
};

// Builds the env of `root` (MakeVecEnv) with num_envs envs, resets with seed 0 and steps it
// with uniformly random actions in the action bounds (fixed RNG) for at least `seconds` of
// wall time (and at least one step), in rounds of at most 0.5 s, each followed by a round
// of the bare solver (EnvBenchResult) of a fifth of its length.
EnvBenchResult BenchEnv(const vsl::io::ConfigTable& root, int num_envs, double seconds,
                        int threads);

// BenchEnv's env steps per second (steps x num_envs / wall) alone.
double BenchEnvStepsPerSecond(const vsl::io::ConfigTable& root, int num_envs, double seconds,
                              int threads);

}  // namespace vsl::envs

#endif  // VSL_ENVS_ENV_BENCH_H_
