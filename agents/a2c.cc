#include "agents/a2c.h"

namespace vsl::agents {

UpdateStats A2C::Update(const RolloutBuffer& buffer, double learning_rate, at::Generator&) {
  UpdateStats stats;
  const Batch b = Wrap(buffer);
  const int64_t n = world() * buffer.size();  // the global batch (algorithm.h)
  const EvalResult ev = policy_->Evaluate(b.obs, b.raw_actions);
  const torch::Tensor adv =
      NormalizeAdvantages({b.advantages}, options_.normalize_advantages, n)[0];
  const torch::Tensor policy_loss = -GlobalMean(adv * ev.logp, n);
  const torch::Tensor value_loss = 0.5 * GlobalMean((b.returns - ev.value).pow(2), n);
  const torch::Tensor entropy = GlobalMean(ev.entropy, n);
  const torch::Tensor loss =
      policy_loss + options_.vf_coef * value_loss - options_.ent_coef * entropy;
  std::vector<double> d{policy_loss.item<double>(), value_loss.item<double>(),
                        entropy.item<double>()};
  const bool ok = GradientStep(loss, learning_rate, &stats, &d);
  stats.policy_loss = d[0];
  stats.value_loss = d[1];
  stats.entropy = d[2];
  if (!ok) return stats;
  // KL between the acting policy and the updated one on the rollout (diagnostic only).
  torch::NoGradGuard no_grad;
  const torch::Tensor new_logp = policy_->Evaluate(b.obs, b.raw_actions).logp;
  const torch::Tensor log_ratio = new_logp - b.logp;
  std::vector<double> kl{GlobalMean((torch::exp(log_ratio) - 1.0) - log_ratio, n).item<double>()};
  SumOverRanks(&kl);
  stats.approx_kl = kl[0];
  if (!std::isfinite(stats.approx_kl)) stats.finite = false;
  return stats;
}

}  // namespace vsl::agents
