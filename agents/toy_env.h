// A small deterministic VecEnv for tests and smoke runs of the learning code (the traffic env
// lives in envs/). Contextual 1-D target tracking: each observation x is drawn uniformly from
// [-obs_scale, obs_scale]^obs_dim, the best action is
//     a*(x) = mid + 0.35 (high - low) x_0 / obs_scale,   mid = (low + high) / 2,
// and the reward is -((a - a*) / (high - low))^2 (so in [-1, 0]). Episodes are truncated after
// max_episode_steps and, with terminate_prob > 0, terminated at random. Same-step autoreset
// as in vec_env.h. Everything (RNGs, counters, observations) is in SaveState().
#ifndef VSL_AGENTS_TOY_ENV_H_
#define VSL_AGENTS_TOY_ENV_H_

#include <cstdint>
#include <string>
#include <vector>

#include "envs/vec_env.h"

namespace vsl::agents {

struct ToyEnvOptions {
  int num_envs = 4;
  int obs_dim = 2;
  double action_low = 0.02;   // veh/m
  double action_high = 0.12;  // veh/m
  double obs_scale = 20.0;    // m/s-like magnitudes, to exercise the normalizer
  int max_episode_steps = 16;
  double terminate_prob = 0.0;
  int64_t nan_reward_after_steps = -1;  // >= 0: rewards become NaN after this many env steps
};

class ToyTrackingVecEnv : public envs::VecEnv {
 public:
  explicit ToyTrackingVecEnv(const ToyEnvOptions& options);
  const envs::EnvSpec& spec() const override { return spec_; }
  int num_envs() const override { return options_.num_envs; }
  void Reset(uint64_t seed, std::vector<float>* obs) override;
  void Step(const std::vector<float>& actions, envs::StepResult* out) override;
  std::string SaveState() const override;
  void LoadState(const std::string& bytes) override;

  double Target(const float* x) const;  // a*(x)

 private:
  double Uniform(int i);  // [0, 1) from env i's SplitMix64 stream
  void Draw(int i);       // new observation for env i

  ToyEnvOptions options_;
  envs::EnvSpec spec_;
  std::vector<uint64_t> rng_;
  std::vector<int32_t> episode_step_;
  std::vector<float> obs_;
  int64_t total_steps_ = 0;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_TOY_ENV_H_
