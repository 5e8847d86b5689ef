#include "agents/ppo.h"

#include <stdexcept>

#include "agents/flat_learner.h"

namespace vsl::agents {

PPO::PPO(ActorCritic policy, const TrainOptions& options) : Algorithm(std::move(policy), options) {}
PPO::~PPO() = default;

UpdateStats PPO::Update(const RolloutBuffer& buffer, double learning_rate, at::Generator& gen) {
  used_flat_ = options_.learner == "flat" &&
               FlatPpoLearner::Unsupported(*policy_, options_, world()).empty();
  if (!used_flat_) return TorchUpdate(buffer, learning_rate, gen);
  if (!flat_) flat_ = std::make_unique<FlatPpoLearner>(policy_, &optimizer_, options_);
  return flat_->Update(buffer, learning_rate, gen);
}

UpdateStats PPO::TorchUpdate(const RolloutBuffer& buffer, double learning_rate,
                             at::Generator& gen) {
  UpdateStats stats;
  const Batch b = Wrap(buffer);
  // Data parallel: the permutation runs over the global batch of W ranks (the same on every
  // rank); a rank takes the samples of each minibatch that it holds (algorithm.h).
  const int w = world();
  const int64_t envs = buffer.num_envs(), global_envs = w * envs;
  const int64_t n = w * buffer.size();
  if (n % options_.minibatches != 0)
    throw std::logic_error("PPO: minibatches does not divide the batch");
  const int64_t mb = n / options_.minibatches;
  const int rank = comm_ != nullptr ? comm_->rank() : 0;
  const double eps = options_.clip_range;
  UpdateSums sums;
  for (int epoch = 0; epoch < options_.ppo_epochs; ++epoch) {
    const torch::Tensor perm = torch::randperm(n, gen, torch::kLong);
    double epoch_kl = 0;
    int64_t epoch_count = 0;
    // This rank's samples of every minibatch, and their normalized advantages (the statistics
    // of all minibatches of the epoch in one all-reduce).
    std::vector<torch::Tensor> idxs, advs;
    for (int64_t start = 0; start < n; start += mb) {
      torch::Tensor idx = perm.slice(0, start, start + mb);
      if (w > 1) {
        const torch::Tensor env = idx.remainder(global_envs);
        const torch::Tensor mine = env.div(envs, "floor") == rank;
        idx = (idx.div(global_envs, "floor") * envs + env.remainder(envs)).masked_select(mine);
      }
      idxs.push_back(idx);
      advs.push_back(b.advantages.index_select(0, idx));
    }
    advs = NormalizeAdvantages(std::move(advs), options_.normalize_advantages, mb);
    for (size_t m = 0; m < idxs.size(); ++m) {
      const torch::Tensor& idx = idxs[m];
      const torch::Tensor& adv = advs[m];
      const torch::Tensor obs = b.obs.index_select(0, idx);
      const torch::Tensor u = b.raw_actions.index_select(0, idx);
      const torch::Tensor old_logp = b.logp.index_select(0, idx);
      const torch::Tensor old_v = b.values.index_select(0, idx);
      const torch::Tensor ret = b.returns.index_select(0, idx);

      const EvalResult ev = policy_->Evaluate(obs, u);
      const torch::Tensor log_ratio = ev.logp - old_logp;
      const torch::Tensor ratio = torch::exp(log_ratio);
      const torch::Tensor pg =
          GlobalMean(torch::max(-adv * ratio, -adv * torch::clamp(ratio, 1 - eps, 1 + eps)), mb);
      torch::Tensor value_loss;
      if (options_.clip_range_vf > 0.0) {
        const double c = options_.clip_range_vf;
        const torch::Tensor v_clipped = old_v + torch::clamp(ev.value - old_v, -c, c);
        value_loss =
            0.5 * GlobalMean(torch::max((ev.value - ret).pow(2), (v_clipped - ret).pow(2)), mb);
      } else {
        value_loss = 0.5 * GlobalMean((ev.value - ret).pow(2), mb);
      }
      const torch::Tensor entropy = GlobalMean(ev.entropy, mb);
      const torch::Tensor loss = pg - options_.ent_coef * entropy + options_.vf_coef * value_loss;
      // Diagnostics (the KL also drives the early stop, so every rank must see the same
      // value): this rank's shares, summed over the ranks in the gradient all-reduce.
      std::vector<double> d(5);
      {
        torch::NoGradGuard no_grad;
        d[0] = GlobalMean((ratio - 1.0) - log_ratio, mb).item<double>();
        d[1] = GlobalMean(((ratio - 1.0).abs() > eps).to(torch::kFloat64), mb).item<double>();
        d[2] = pg.item<double>();
        d[3] = value_loss.item<double>();
        d[4] = entropy.item<double>();
      }
      const bool ok = GradientStep(loss, learning_rate, &stats, &d);
      sums.Add(d[2], d[3], d[4], d[0], d[1]);
      epoch_kl += d[0];
      ++epoch_count;
      if (!ok) {
        sums.WriteLosses(&stats);
        return stats;
      }
    }
    if (options_.target_kl > 0.0 && epoch_kl / epoch_count > options_.target_kl) break;
  }
  sums.Write(&stats);
  return stats;
}

}  // namespace vsl::agents
