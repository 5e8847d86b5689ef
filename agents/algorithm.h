// Common base of the policy-gradient updates (A2C, PPO): one Adam optimizer over all
// parameters of the ActorCritic, global gradient-norm clipping, the learning rate set per
// update by the trainer's schedule, and a finiteness check of every loss.
#ifndef VSL_AGENTS_ALGORITHM_H_
#define VSL_AGENTS_ALGORITHM_H_

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <torch/types.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/optim/adam.h>

#include "agents/options.h"
#include "agents/policy.h"
#include "agents/rollout_buffer.h"

namespace vsl::agents {

struct UpdateStats {
  double policy_loss = 0.0;
  double value_loss = 0.0;
  double entropy = 0.0;
  double approx_kl = 0.0;      // E[(r - 1) - log r], r = pi_new / pi_old (Schulman's k3)
  double clip_fraction = 0.0;  // PPO: share of samples with |r - 1| > clip_range
  double grad_norm = 0.0;      // global norm before clipping (last gradient step)
  int64_t gradient_steps = 0;
  bool finite = true;          // false: a loss or gradient was NaN/inf; no step was taken
};

class Algorithm {
 public:
  virtual ~Algorithm() = default;
  // One update from a full buffer whose returns/advantages are computed. `gen` drives any
  // randomness (PPO minibatch permutations).
  virtual UpdateStats Update(const RolloutBuffer& buffer, double learning_rate,
                             at::Generator& gen) = 0;
  torch::optim::Adam& optimizer() { return optimizer_; }

 protected:
  Algorithm(ActorCritic policy, const TrainOptions& options)
      : policy_(std::move(policy)),
        options_(options),
        optimizer_(policy_->parameters(), torch::optim::AdamOptions(options.learning_rate)
                                              .eps(options.adam_eps)) {}

  // zero_grad, backward, global norm clip, Adam step at `lr`. Returns false (and takes no
  // step) when the loss or the gradient norm is not finite.
  bool GradientStep(const torch::Tensor& loss, double lr, UpdateStats* stats) {
    if (!std::isfinite(loss.item<double>())) {
      stats->finite = false;
      return false;
    }
    optimizer_.zero_grad();
    loss.backward();
    const double max_norm =
        options_.max_grad_norm > 0.0 ? options_.max_grad_norm : std::numeric_limits<double>::infinity();
    const double norm = torch::nn::utils::clip_grad_norm_(policy_->parameters(), max_norm);
    stats->grad_norm = norm;
    if (!std::isfinite(norm)) {
      stats->finite = false;
      return false;
    }
    for (auto& group : optimizer_.param_groups())
      static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
    optimizer_.step();
    ++stats->gradient_steps;
    return true;
  }

  // Flattened tensor views of the buffer (no copy; the buffer outlives the update).
  struct Batch {
    torch::Tensor obs, raw_actions, logp, values, advantages, returns;
  };
  static Batch Wrap(const RolloutBuffer& b) {
    auto f = [](const std::vector<float>& v, std::vector<int64_t> shape) {
      return torch::from_blob(const_cast<float*>(v.data()), shape, torch::kFloat32);
    };
    const int64_t n = b.size();
    return {f(b.obs(), {n, b.obs_dim()}), f(b.raw_actions(), {n}), f(b.logp(), {n}),
            f(b.values(), {n}),          f(b.advantages(), {n}),  f(b.returns(), {n})};
  }
  static torch::Tensor NormalizeAdvantages(const torch::Tensor& adv, bool enabled) {
    if (!enabled || adv.numel() < 2) return adv;
    return (adv - adv.mean()) / (adv.std() + 1e-8);
  }

  ActorCritic policy_;
  TrainOptions options_;
  torch::optim::Adam optimizer_;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_ALGORITHM_H_
