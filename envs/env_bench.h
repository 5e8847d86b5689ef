// Environment throughput for `vsl bench env` (not a test: speed is measured, not asserted).
#ifndef VSL_ENVS_ENV_BENCH_H_
#define VSL_ENVS_ENV_BENCH_H_

#include "src/io/config.h"

namespace vsl::envs {

// Builds the env of `root` (MakeVecEnv) with num_envs envs, resets with seed 0 and steps it
// with uniformly random actions in the action bounds (fixed RNG) for at least `seconds` of
// wall time (and at least one step). Returns env steps per second (steps x num_envs / wall).
double BenchEnvStepsPerSecond(const vsl::io::ConfigTable& root, int num_envs, double seconds,
                              int threads);

}  // namespace vsl::envs

#endif  // VSL_ENVS_ENV_BENCH_H_
