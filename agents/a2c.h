// Advantage actor-critic: the paper's Algorithm "RL Policy Training Procedure" (TD
// actor-critic) batched over the vector env (Mnih et al. 2016, synchronous A2C).
// With train.n_steps = 1 and train.gae_lambda = 0 the advantage is the TD(0) error
//     delta = r + gamma V(s') - V(s),
// and one gradient step on
//     L = -mean(delta * log pi(a|s)) + vf_coef * 0.5 mean((r + gamma V(s') - V(s))^2)
//         - ent_coef * mean(H)
// moves the actor along delta grad log pi and the critic along delta grad V, i.e. the
// paper's theta and w updates with beta / alpha = vf_coef (targets are held constant).
// With n_steps > 1 the targets are GAE(lambda) / n-step returns (rollout_buffer.h).
#ifndef VSL_AGENTS_A2C_H_
#define VSL_AGENTS_A2C_H_

#include "agents/algorithm.h"

namespace vsl::agents {

class A2C : public Algorithm {
 public:
  A2C(ActorCritic policy, const TrainOptions& options) : Algorithm(std::move(policy), options) {}
  UpdateStats Update(const RolloutBuffer& buffer, double learning_rate,
                     at::Generator& gen) override;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_A2C_H_
