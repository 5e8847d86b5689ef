// `vsl bench env` measurement (env_bench.h).
#include "envs/env_bench.h"

#include <chrono>
#include <random>
#include <stdexcept>

#include "envs/env_factory.h"

namespace vsl::envs {

double BenchEnvStepsPerSecond(const vsl::io::ConfigTable& root, int num_envs, double seconds,
                              int threads) {
  if (num_envs < 1) throw std::invalid_argument("bench env: --envs must be >= 1");
  if (!(seconds >= 0.0)) throw std::invalid_argument("bench env: --seconds must be >= 0");
  std::unique_ptr<VecEnv> env = MakeVecEnv(root, num_envs, threads);
  const EnvSpec& spec = env->spec();
  std::vector<float> obs;
  env->Reset(0, &obs);
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<float> act(static_cast<float>(spec.action_low),
                                            static_cast<float>(spec.action_high));
  std::vector<float> actions(num_envs);
  StepResult out;
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  int64_t steps = 0;
  double elapsed = 0.0;
  do {
    for (float& a : actions) a = act(rng);
    env->Step(actions, &out);
    ++steps;
    elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  } while (elapsed < seconds);
  return static_cast<double>(steps) * num_envs / elapsed;
}

}  // namespace vsl::envs
