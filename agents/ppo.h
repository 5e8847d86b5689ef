// PPO-clip (Schulman et al. 2017, eq. 7) on the same rollout storage, following CleanRL's
// ppo_continuous_action.py: train.ppo_epochs passes over the batch in train.minibatches
// random minibatches (permutation drawn from the trainer's generator), per-minibatch
// advantage normalization, clipped surrogate
//     L_pi = mean(max(-A r, -A clip(r, 1 - eps, 1 + eps))),   r = exp(logp_new - logp_old),
// value loss 0.5 (V - R)^2, or with train.clip_range_vf > 0 the clipped form
//     0.5 max((V - R)^2, (V_old + clip(V - V_old, -c, c) - R)^2),
// entropy bonus, and early stop of the epochs when approx_kl > train.target_kl (if > 0).
#ifndef VSL_AGENTS_PPO_H_
#define VSL_AGENTS_PPO_H_

#include <memory>

#include "agents/algorithm.h"

namespace vsl::agents {

class FlatPpoLearner;

// train.learner = "flat" (the default): the update runs in agents/flat_learner.h where it
// supports the run (one process, a hidden layer), else LibTorch's autograd and torch::optim.
class PPO : public Algorithm {
 public:
  PPO(ActorCritic policy, const TrainOptions& options);
  ~PPO() override;
  UpdateStats Update(const RolloutBuffer& buffer, double learning_rate,
                     at::Generator& gen) override;
  // True when the last Update ran the flat learner.
  bool used_flat_learner() const { return used_flat_; }

 private:
  UpdateStats TorchUpdate(const RolloutBuffer& buffer, double learning_rate, at::Generator& gen);
  std::unique_ptr<FlatPpoLearner> flat_;
  bool used_flat_ = false;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_PPO_H_
