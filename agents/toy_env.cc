#include "agents/toy_env.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "src/util/random.h"

namespace vsl::agents {

ToyTrackingVecEnv::ToyTrackingVecEnv(const ToyEnvOptions& options) : options_(options) {
  if (options.num_envs < 1 || options.obs_dim < 1 || options.max_episode_steps < 1 ||
      !(options.action_high > options.action_low))
    throw std::invalid_argument("ToyTrackingVecEnv: bad options");
  spec_.obs_dim = options.obs_dim;
  for (int k = 0; k < options.obs_dim; ++k) spec_.obs_positions_m.push_back(-500.0 * (k + 1));
  spec_.action_low = options.action_low;
  spec_.action_high = options.action_high;
  spec_.max_episode_steps = options.max_episode_steps;
  rng_.assign(options.num_envs, 0);
  episode_step_.assign(options.num_envs, 0);
  obs_.assign(static_cast<size_t>(options.num_envs) * options.obs_dim, 0.0f);
}

double ToyTrackingVecEnv::Uniform(int i) {
  // A SplitMix64 generator (src/util/random.h): one 64-bit word of state per env.
  const uint64_t z = SplitMix64(rng_[i]);
  rng_[i] += 0x9E3779B97F4A7C15ull;
  return Unit(z);
}

void ToyTrackingVecEnv::Draw(int i) {
  for (int k = 0; k < options_.obs_dim; ++k)
    obs_[static_cast<size_t>(i) * options_.obs_dim + k] =
        static_cast<float>(options_.obs_scale * (2.0 * Uniform(i) - 1.0));
}

double ToyTrackingVecEnv::Target(const float* x) const {
  const double mid = 0.5 * (options_.action_low + options_.action_high);
  return mid + 0.35 * (options_.action_high - options_.action_low) * x[0] / options_.obs_scale;
}

void ToyTrackingVecEnv::Reset(uint64_t seed, std::vector<float>* obs) {
  for (int i = 0; i < options_.num_envs; ++i) {
    rng_[i] = seed + static_cast<uint64_t>(i);
    episode_step_[i] = 0;
    Draw(i);
  }
  total_steps_ = 0;
  *obs = obs_;
}

void ToyTrackingVecEnv::Step(const std::vector<float>& actions, envs::StepResult* out) {
  const int n = options_.num_envs, d = options_.obs_dim;
  if (static_cast<int>(actions.size()) != n)
    throw std::invalid_argument("ToyTrackingVecEnv::Step: wrong number of actions");
  out->reward.assign(n, 0.0f);
  out->terminated.assign(n, 0);
  out->truncated.assign(n, 0);
  out->final_obs.assign(static_cast<size_t>(n) * d, 0.0f);
  out->info.assign(n, envs::EnvInfo());
  const double range = options_.action_high - options_.action_low;
  for (int i = 0; i < n; ++i) {
    const float* x = &obs_[static_cast<size_t>(i) * d];
    const double a =
        std::clamp(static_cast<double>(actions[i]), options_.action_low, options_.action_high);
    const double err = (a - Target(x)) / range;
    double r = -err * err;
    if (options_.nan_reward_after_steps >= 0 && total_steps_ >= options_.nan_reward_after_steps)
      r = std::numeric_limits<double>::quiet_NaN();
    out->reward[i] = static_cast<float>(r);
    out->info[i].rho_b = a;
    out->info[i].throughput_veh_per_h = 1000.0 * (1.0 + r);
    ++episode_step_[i];
    const bool terminated = options_.terminate_prob > 0.0 && Uniform(i) < options_.terminate_prob;
    const bool truncated = !terminated && episode_step_[i] >= options_.max_episode_steps;
    out->info[i].episode_step = episode_step_[i];
    // The next observation of the same episode (the transition ignores the action).
    Draw(i);
    if (terminated || truncated) {
      std::copy(obs_.begin() + static_cast<size_t>(i) * d,
                obs_.begin() + static_cast<size_t>(i + 1) * d,
                out->final_obs.begin() + static_cast<size_t>(i) * d);
      out->terminated[i] = terminated;
      out->truncated[i] = truncated;
      episode_step_[i] = 0;
      Draw(i);  // first observation of the next episode (same-step autoreset)
    }
  }
  ++total_steps_;
  out->obs = obs_;
}

std::string ToyTrackingVecEnv::SaveState() const {
  std::string s;
  auto put = [&s](const void* p, size_t n) { s.append(static_cast<const char*>(p), n); };
  const int32_t n = options_.num_envs, d = options_.obs_dim;
  put(&n, sizeof(n));
  put(&d, sizeof(d));
  put(&total_steps_, sizeof(total_steps_));
  put(rng_.data(), rng_.size() * sizeof(uint64_t));
  put(episode_step_.data(), episode_step_.size() * sizeof(int32_t));
  put(obs_.data(), obs_.size() * sizeof(float));
  return s;
}

void ToyTrackingVecEnv::LoadState(const std::string& bytes) {
  const size_t expect = 2 * sizeof(int32_t) + sizeof(int64_t) + rng_.size() * sizeof(uint64_t) +
                        episode_step_.size() * sizeof(int32_t) + obs_.size() * sizeof(float);
  if (bytes.size() != expect) throw std::invalid_argument("ToyTrackingVecEnv: bad state size");
  const char* p = bytes.data();
  auto get = [&p](void* dst, size_t n) {
    std::memcpy(dst, p, n);
    p += n;
  };
  int32_t n = 0, d = 0;
  get(&n, sizeof(n));
  get(&d, sizeof(d));
  if (n != options_.num_envs || d != options_.obs_dim)
    throw std::invalid_argument("ToyTrackingVecEnv: state of another shape");
  get(&total_steps_, sizeof(total_steps_));
  get(rng_.data(), rng_.size() * sizeof(uint64_t));
  get(episode_step_.data(), episode_step_.size() * sizeof(int32_t));
  get(obs_.data(), obs_.size() * sizeof(float));
}

}  // namespace vsl::agents
