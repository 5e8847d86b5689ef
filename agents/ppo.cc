#include "agents/ppo.h"

#include <stdexcept>

namespace vsl::agents {

UpdateStats PPO::Update(const RolloutBuffer& buffer, double learning_rate, at::Generator& gen) {
  UpdateStats stats;
  const Batch b = Wrap(buffer);
  const int64_t n = buffer.size();
  if (n % options_.minibatches != 0)
    throw std::logic_error("PPO: minibatches does not divide the batch");
  const int64_t mb = n / options_.minibatches;
  const double eps = options_.clip_range;
  double sum_pl = 0, sum_vl = 0, sum_ent = 0, sum_kl = 0, sum_cf = 0;
  int64_t count = 0;
  for (int epoch = 0; epoch < options_.ppo_epochs; ++epoch) {
    const torch::Tensor perm = torch::randperm(n, gen, torch::kLong);
    double epoch_kl = 0;
    int64_t epoch_count = 0;
    for (int64_t start = 0; start < n; start += mb) {
      const torch::Tensor idx = perm.slice(0, start, start + mb);
      const torch::Tensor obs = b.obs.index_select(0, idx);
      const torch::Tensor u = b.raw_actions.index_select(0, idx);
      const torch::Tensor old_logp = b.logp.index_select(0, idx);
      const torch::Tensor old_v = b.values.index_select(0, idx);
      const torch::Tensor ret = b.returns.index_select(0, idx);
      const torch::Tensor adv =
          NormalizeAdvantages(b.advantages.index_select(0, idx), options_.normalize_advantages);

      const EvalResult ev = policy_->Evaluate(obs, u);
      const torch::Tensor log_ratio = ev.logp - old_logp;
      const torch::Tensor ratio = torch::exp(log_ratio);
      const torch::Tensor pg = torch::max(-adv * ratio, -adv * torch::clamp(ratio, 1 - eps, 1 + eps))
                                   .mean();
      torch::Tensor value_loss;
      if (options_.clip_range_vf > 0.0) {
        const double c = options_.clip_range_vf;
        const torch::Tensor v_clipped = old_v + torch::clamp(ev.value - old_v, -c, c);
        value_loss =
            0.5 * torch::max((ev.value - ret).pow(2), (v_clipped - ret).pow(2)).mean();
      } else {
        value_loss = 0.5 * (ev.value - ret).pow(2).mean();
      }
      const torch::Tensor entropy = ev.entropy.mean();
      const torch::Tensor loss = pg - options_.ent_coef * entropy + options_.vf_coef * value_loss;
      {
        torch::NoGradGuard no_grad;
        const double kl = ((ratio - 1.0) - log_ratio).mean().item<double>();
        sum_kl += kl;
        epoch_kl += kl;
        sum_cf += ((ratio - 1.0).abs() > eps).to(torch::kFloat64).mean().item<double>();
      }
      sum_pl += pg.item<double>();
      sum_vl += value_loss.item<double>();
      sum_ent += entropy.item<double>();
      ++count;
      ++epoch_count;
      if (!GradientStep(loss, learning_rate, &stats)) {
        stats.policy_loss = sum_pl / count;
        stats.value_loss = sum_vl / count;
        return stats;
      }
    }
    if (options_.target_kl > 0.0 && epoch_kl / epoch_count > options_.target_kl) break;
  }
  stats.policy_loss = sum_pl / count;
  stats.value_loss = sum_vl / count;
  stats.entropy = sum_ent / count;
  stats.approx_kl = sum_kl / count;
  stats.clip_fraction = sum_cf / count;
  if (!std::isfinite(stats.policy_loss) || !std::isfinite(stats.value_loss)) stats.finite = false;
  return stats;
}

}  // namespace vsl::agents
