// Actor-critic network for the one-dimensional action rho_b (DESIGN.md sections 1, 7).
//
// Actor: a Gaussian u ~ N(mu(s), sigma) with a state-independent log sigma (SB3/CleanRL
// continuous PPO), squashed into the action bounds [low, high] (Haarnoja et al. 2018, SAC,
// appendix C):
//     a = low + (high - low)/2 * (tanh(u) + 1).
// Change of variables: log pi(a|s) = log N(u; mu, sigma) - log|da/du| with
//     log|da/du| = log((high - low)/2) + log(1 - tanh(u)^2),
// and log(1 - tanh(u)^2) is evaluated as 2 * (log 2 - u - softplus(-2u)), which is exact and
// never takes the log of a number that rounds to 0 for large |u|. The rollout stores the raw
// u, so no atanh of a saturated action is ever needed. The deterministic action is the
// squashed mean, low + (high - low)/2 * (tanh(mu) + 1). Actions are clamped to [low, high]
// after the squash, which only removes float rounding at saturation.
// Entropy bonus: the entropy of the pre-squash Gaussian, 0.5 + 0.5 log(2 pi) + log sigma
// (the squashed entropy has no closed form; SB3 makes the same choice for its estimate).
//
// Critic: V(s), a separate MLP trunk or the actor's trunk (agent.shared_trunk).
// Hidden layers: Linear + tanh/relu; init orthogonal with gain sqrt(2) (hidden), 0.01 (mean
// head) and 1 (value head), zero biases (Engstrom et al. 2020; CleanRL).
//
// Observation normalization (RunningMeanStd): running mean/var of raw observations, merged
// batch by batch with Chan et al.'s parallel form of Welford's algorithm, stored as float64
// module buffers (so they are in checkpoints and in the exported module):
//     obs_n = clamp((obs - mean) / sqrt(var + 1e-8), -obs_clip, obs_clip).
#ifndef VSL_AGENTS_POLICY_H_
#define VSL_AGENTS_POLICY_H_

#include <torch/nn/module.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

#include <vector>

#include "agents/options.h"

namespace vsl::agents {

class RunningMeanStdImpl : public torch::nn::Module {
 public:
  static constexpr double kVarEps = 1e-8;
  explicit RunningMeanStdImpl(int dim);
  // Merges a batch [B, dim] of raw observations (Chan, Golub & LeVeque 1979).
  void Update(const torch::Tensor& batch);
  // float32 [B, dim] -> normalized and clipped float32.
  torch::Tensor Normalize(const torch::Tensor& obs, double clip) const;
  // float32 mean and sqrt(var + eps), as used by Normalize (and by the export).
  torch::Tensor mean_f32() const;
  torch::Tensor std_f32() const;

  torch::Tensor mean, var, count;  // float64 buffers [dim], [dim], [1]
};
TORCH_MODULE(RunningMeanStd);

struct ActResult {
  torch::Tensor raw_action;  // [B] pre-squash sample u
  torch::Tensor action;      // [B] squashed into [low, high]
  torch::Tensor logp;        // [B] log pi(a|s) including the tanh correction
  torch::Tensor value;       // [B] V(s)
};

struct EvalResult {
  torch::Tensor logp;     // [B]
  torch::Tensor entropy;  // [B] pre-squash Gaussian entropy
  torch::Tensor value;    // [B]
};

class ActorCriticImpl : public torch::nn::Module {
 public:
  ActorCriticImpl(int obs_dim, double action_low, double action_high,
                  const PolicyOptions& options);

  // Raw observations [B, obs_dim] float32 -> normalized (does not update the statistics).
  torch::Tensor NormalizeObs(const torch::Tensor& raw_obs) const;
  // Updates the running statistics with raw observations (no-op when obs_norm = false).
  void UpdateObsStats(const torch::Tensor& raw_obs);

  // All of the following take normalized observations.
  torch::Tensor ActionMean(const torch::Tensor& obs_n);  // [B] mu(s), pre-squash
  torch::Tensor Value(const torch::Tensor& obs_n);       // [B]
  // Samples u ~ N(mu, sigma) with `gen` (exact resume needs an explicit generator).
  ActResult Act(const torch::Tensor& obs_n, at::Generator& gen);
  // The same with given standard normal noise [B]: u = mu + sigma * noise (a distributed
  // trainer draws the noise of all ranks' envs from one generator and takes its rows).
  ActResult Act(const torch::Tensor& obs_n, const torch::Tensor& noise);
  EvalResult Evaluate(const torch::Tensor& obs_n, const torch::Tensor& raw_actions);
  torch::Tensor DeterministicAction(const torch::Tensor& obs_n);  // [B] squash(mu)

  torch::Tensor Squash(const torch::Tensor& u) const;
  // log N(u; mean, exp(log_std)) - log|da/du| (see the file comment).
  static torch::Tensor SquashedLogProb(const torch::Tensor& u, const torch::Tensor& mean,
                                       const torch::Tensor& log_std, double low, double high);
  // log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)).
  static torch::Tensor LogOneMinusTanhSq(const torch::Tensor& u);

  int obs_dim() const { return obs_dim_; }
  double action_low() const { return low_; }
  double action_high() const { return high_; }
  const PolicyOptions& options() const { return options_; }
  const std::vector<torch::nn::Linear>& actor_layers() const { return actor_layers_; }
  const std::vector<torch::nn::Linear>& critic_layers() const { return critic_layers_; }
  const torch::nn::Linear& mean_head() const { return mean_head_; }
  const torch::nn::Linear& value_head() const { return value_head_; }
  const torch::Tensor& log_std() const { return log_std_; }
  const RunningMeanStd& obs_rms() const { return obs_rms_; }

 private:
  torch::Tensor Trunk(const std::vector<torch::nn::Linear>& layers, torch::Tensor x) const;
  torch::Tensor CriticFeatures(const torch::Tensor& obs_n);

  int obs_dim_;
  double low_, high_;
  PolicyOptions options_;
  std::vector<torch::nn::Linear> actor_layers_, critic_layers_;
  torch::nn::Linear mean_head_{nullptr}, value_head_{nullptr};
  torch::Tensor log_std_;
  RunningMeanStd obs_rms_{nullptr};
};
TORCH_MODULE(ActorCritic);

// True when every parameter and buffer of `module` is finite.
bool AllFinite(const torch::nn::Module& module);

}  // namespace vsl::agents

#endif  // VSL_AGENTS_POLICY_H_
