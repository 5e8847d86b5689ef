#include "agents/rollout_buffer.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace vsl::agents {

void ComputeGae(int T, int N, const float* rewards, const float* values,
                const uint8_t* terminated, const uint8_t* truncated, const float* final_values,
                const float* last_values, double gamma, double lambda, float* advantages,
                float* returns) {
  for (int i = 0; i < N; ++i) {
    double next_adv = 0.0;  // A_{t+1}
    for (int t = T - 1; t >= 0; --t) {
      const int64_t k = static_cast<int64_t>(t) * N + i;
      double next_value;
      bool cut;
      if (terminated[k]) {
        next_value = 0.0;  // the MDP ended: nothing to bootstrap
        cut = true;
      } else if (truncated[k]) {
        next_value = final_values[k];  // time limit: V(final_obs), not V(next episode start)
        cut = true;
      } else {
        next_value = (t == T - 1) ? last_values[i] : values[k + N];
        cut = false;
      }
      const double delta = rewards[k] + gamma * next_value - values[k];
      const double adv = delta + (cut ? 0.0 : gamma * lambda * next_adv);
      advantages[k] = static_cast<float>(adv);
      returns[k] = static_cast<float>(adv + values[k]);
      next_adv = adv;
    }
  }
}

void ComputeNStepReturns(int T, int N, const float* rewards, const uint8_t* terminated,
                         const uint8_t* truncated, const float* final_values,
                         const float* last_values, double gamma, float* returns) {
  for (int i = 0; i < N; ++i) {
    double next_return = last_values[i];  // bootstrap after the last step of the rollout
    for (int t = T - 1; t >= 0; --t) {
      const int64_t k = static_cast<int64_t>(t) * N + i;
      double g;
      if (terminated[k])
        g = rewards[k];
      else if (truncated[k])
        g = rewards[k] + gamma * static_cast<double>(final_values[k]);
      else
        g = rewards[k] + gamma * next_return;
      returns[k] = static_cast<float>(g);
      next_return = g;
    }
  }
}

RolloutBuffer::RolloutBuffer(int n_steps, int num_envs, int obs_dim)
    : n_steps_(n_steps), num_envs_(num_envs), obs_dim_(obs_dim) {
  if (n_steps < 1 || num_envs < 1 || obs_dim < 1)
    throw std::invalid_argument("RolloutBuffer: n_steps, num_envs and obs_dim must be >= 1");
  const size_t tn = static_cast<size_t>(n_steps) * num_envs;
  obs_.resize(tn * obs_dim);
  raw_actions_.resize(tn);
  logp_.resize(tn);
  values_.resize(tn);
  rewards_.resize(tn);
  final_values_.resize(tn);
  terminated_.resize(tn);
  truncated_.resize(tn);
  advantages_.resize(tn);
  returns_.resize(tn);
}

void RolloutBuffer::Add(const float* obs, const float* raw_actions, const float* logp,
                        const float* values, const float* rewards, const uint8_t* terminated,
                        const uint8_t* truncated, const float* final_values) {
  if (full()) throw std::logic_error("RolloutBuffer::Add: buffer is full");
  const size_t n = static_cast<size_t>(num_envs_);
  const size_t off = static_cast<size_t>(pos_) * n;
  std::copy(obs, obs + n * obs_dim_, obs_.begin() + off * obs_dim_);
  std::copy(raw_actions, raw_actions + n, raw_actions_.begin() + off);
  std::copy(logp, logp + n, logp_.begin() + off);
  std::copy(values, values + n, values_.begin() + off);
  std::copy(rewards, rewards + n, rewards_.begin() + off);
  std::copy(terminated, terminated + n, terminated_.begin() + off);
  std::copy(truncated, truncated + n, truncated_.begin() + off);
  for (size_t i = 0; i < n; ++i)
    final_values_[off + i] = (truncated[i] && final_values != nullptr) ? final_values[i] : 0.0f;
  ++pos_;
}

void RolloutBuffer::ComputeReturnsAndAdvantages(const float* last_values, double gamma,
                                                double lambda) {
  if (!full())
    throw std::logic_error("RolloutBuffer: returns computed on a partial rollout (" +
                           std::to_string(pos_) + " of " + std::to_string(n_steps_) + ")");
  ComputeGae(n_steps_, num_envs_, rewards_.data(), values_.data(), terminated_.data(),
             truncated_.data(), final_values_.data(), last_values, gamma, lambda,
             advantages_.data(), returns_.data());
}

}  // namespace vsl::agents
