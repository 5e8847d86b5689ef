#include "agents/a2c.h"

namespace vsl::agents {

UpdateStats A2C::Update(const RolloutBuffer& buffer, double learning_rate, at::Generator&) {
  UpdateStats stats;
  const Batch b = Wrap(buffer);
  const EvalResult ev = policy_->Evaluate(b.obs, b.raw_actions);
  const torch::Tensor adv = NormalizeAdvantages(b.advantages, options_.normalize_advantages);
  const torch::Tensor policy_loss = -(adv * ev.logp).mean();
  const torch::Tensor value_loss = 0.5 * (b.returns - ev.value).pow(2).mean();
  const torch::Tensor entropy = ev.entropy.mean();
  const torch::Tensor loss =
      policy_loss + options_.vf_coef * value_loss - options_.ent_coef * entropy;
  stats.policy_loss = policy_loss.item<double>();
  stats.value_loss = value_loss.item<double>();
  stats.entropy = entropy.item<double>();
  if (!GradientStep(loss, learning_rate, &stats)) return stats;
  // KL between the acting policy and the updated one on the rollout (diagnostic only).
  torch::NoGradGuard no_grad;
  const torch::Tensor new_logp = policy_->Evaluate(b.obs, b.raw_actions).logp;
  const torch::Tensor log_ratio = new_logp - b.logp;
  stats.approx_kl = ((torch::exp(log_ratio) - 1.0) - log_ratio).mean().item<double>();
  if (!std::isfinite(stats.approx_kl)) stats.finite = false;
  return stats;
}

}  // namespace vsl::agents
