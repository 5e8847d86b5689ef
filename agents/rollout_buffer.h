// Rollout storage for T vector steps x N envs (SB3's RolloutBuffer), and the return /
// advantage estimators on it. Plain C++ (no LibTorch): the algorithms wrap the arrays with
// torch::from_blob. Layout is time-major, index t * N + i.
//
// End of episodes (vec_env.h, same-step autoreset):
//   terminated[t,i]: the MDP ended; no bootstrap: delta = r - V(s_t).
//   truncated[t,i]:  time limit; bootstrap from the last observation of the finished episode:
//                    delta = r + gamma * V(final_obs) - V(s_t), stored as final_values[t,i].
//   In both cases the advantage recursion is cut at t (s_{t+1} belongs to the next episode).
#ifndef VSL_AGENTS_ROLLOUT_BUFFER_H_
#define VSL_AGENTS_ROLLOUT_BUFFER_H_

#include <cstdint>
#include <vector>

namespace vsl::agents {

// Generalized advantage estimation (Schulman et al. 2016, eq. 16):
//   delta_t = r_t + gamma * nextV_t - V(s_t),   A_t = delta_t + gamma * lambda * c_t * A_{t+1},
// with nextV_t = V(s_{t+1}) (values[t+1] or last_values after the last step), 0 when
// terminated, final_values when truncated; c_t = 0 when the episode ended at t, else 1.
// returns = A + V are the lambda-returns (lambda = 0: TD(0) targets of the paper's
// Algorithm 1; lambda = 1: n-step returns bootstrapped at the end of the rollout).
// All arrays are T*N (last_values: N). Accumulates in double.
void ComputeGae(int T, int N, const float* rewards, const float* values,
                const uint8_t* terminated, const uint8_t* truncated, const float* final_values,
                const float* last_values, double gamma, double lambda, float* advantages,
                float* returns);

// Discounted n-step returns computed directly, R_t = r_t + gamma * R_{t+1} with the same
// termination / truncation rules (R = r_t at termination, r_t + gamma * V(final_obs) at
// truncation, bootstrap last_values after step T-1). Equals ComputeGae with lambda = 1; kept
// as an independent reference for tests and for A2C with gae_lambda = 1.
void ComputeNStepReturns(int T, int N, const float* rewards, const uint8_t* terminated,
                         const uint8_t* truncated, const float* final_values,
                         const float* last_values, double gamma, float* returns);

class RolloutBuffer {
 public:
  RolloutBuffer(int n_steps, int num_envs, int obs_dim);

  // Appends one vector step. obs: N*obs_dim (normalized observations the policy saw),
  // raw_actions: N (pre-squash Gaussian samples u), logp/values/rewards: N,
  // final_values: N, read where truncated (V(final_obs)); may be null if nothing truncated.
  void Add(const float* obs, const float* raw_actions, const float* logp, const float* values,
           const float* rewards, const uint8_t* terminated, const uint8_t* truncated,
           const float* final_values);
  // Fills advantages() and returns() once full; last_values = V(obs after the last step).
  void ComputeReturnsAndAdvantages(const float* last_values, double gamma, double lambda);
  void Clear() { pos_ = 0; }

  bool full() const { return pos_ == n_steps_; }
  int n_steps() const { return n_steps_; }
  int num_envs() const { return num_envs_; }
  int obs_dim() const { return obs_dim_; }
  int64_t size() const { return static_cast<int64_t>(n_steps_) * num_envs_; }

  const std::vector<float>& obs() const { return obs_; }
  const std::vector<float>& raw_actions() const { return raw_actions_; }
  const std::vector<float>& logp() const { return logp_; }
  const std::vector<float>& values() const { return values_; }
  const std::vector<float>& rewards() const { return rewards_; }
  const std::vector<uint8_t>& terminated() const { return terminated_; }
  const std::vector<uint8_t>& truncated() const { return truncated_; }
  const std::vector<float>& final_values() const { return final_values_; }
  const std::vector<float>& advantages() const { return advantages_; }
  const std::vector<float>& returns() const { return returns_; }

 private:
  int n_steps_, num_envs_, obs_dim_;
  int pos_ = 0;
  std::vector<float> obs_, raw_actions_, logp_, values_, rewards_, final_values_;
  std::vector<uint8_t> terminated_, truncated_;
  std::vector<float> advantages_, returns_;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_ROLLOUT_BUFFER_H_
