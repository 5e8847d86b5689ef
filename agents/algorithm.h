// Common base of the policy-gradient updates (A2C, PPO): one Adam optimizer over all
// parameters of the ActorCritic, global gradient-norm clipping, the learning rate set per
// update by the trainer's schedule, and a finiteness check of every loss.
//
// Data parallel (DD-PPO, Wijmans et al. 2020; agents/trainer.h): with a Communicator of W > 1
// ranks, each rank holds the rollout of its own E envs, and an update computes what one
// process would on the W * E envs' batch (sample g = t * W E + r E + j is rank r's (t, j)):
// the same global minibatch permutation on every rank (shared generator), each rank's part of
// every minibatch, advantage statistics and losses as sums over all ranks divided by the
// global count, and the gradients summed by one all-reduce before the clip and the Adam step.
// The parameters stay bit-identical on all ranks (the all-reduce gives every rank the same
// bytes); against one process with W * E envs only the float summation order differs.
#ifndef VSL_AGENTS_ALGORITHM_H_
#define VSL_AGENTS_ALGORITHM_H_

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <vector>

// clip_grad.h does not include what it uses: torch/types.h goes first.
// clang-format off
#include <torch/types.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/optim/adam.h>
// clang-format on

#include "agents/communicator.h"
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
  bool finite = true;  // false: a loss or gradient was NaN/inf; no step was taken
  // Wall time of the update's parts (TrainProfile): backward passes (with the gradient
  // all-reduce of a distributed run) and clipping + optimizer steps; the rest of the update
  // is the minibatch forwards and losses.
  double backward_s = 0.0;
  double optimizer_s = 0.0;
};

// PPO's per-minibatch diagnostics summed over one update, and their means (the LibTorch and
// the flat learner keep the same figures the same way).
struct UpdateSums {
  double policy_loss = 0.0, value_loss = 0.0, entropy = 0.0, approx_kl = 0.0, clip_fraction = 0.0;
  int64_t count = 0;
  void Add(double pl, double vl, double ent, double kl, double cf) {
    policy_loss += pl;
    value_loss += vl;
    entropy += ent;
    approx_kl += kl;
    clip_fraction += cf;
    ++count;
  }
  // The losses' means only: a step that failed returns with these.
  void WriteLosses(UpdateStats* s) const {
    s->policy_loss = policy_loss / count;
    s->value_loss = value_loss / count;
  }
  // Every mean; finite = false when a mean loss is not finite.
  void Write(UpdateStats* s) const {
    WriteLosses(s);
    s->entropy = entropy / count;
    s->approx_kl = approx_kl / count;
    s->clip_fraction = clip_fraction / count;
    if (!std::isfinite(s->policy_loss) || !std::isfinite(s->value_loss)) s->finite = false;
  }
};

class Algorithm {
 public:
  virtual ~Algorithm() = default;
  // One update from a full buffer whose returns/advantages are computed. `gen` drives any
  // randomness (PPO minibatch permutations).
  virtual UpdateStats Update(const RolloutBuffer& buffer, double learning_rate,
                             at::Generator& gen) = 0;
  torch::optim::Adam& optimizer() { return optimizer_; }
  // Makes the updates data parallel over comm's ranks (null or one rank: a single process).
  void set_communicator(Communicator* comm) { comm_ = comm; }

 protected:
  Algorithm(ActorCritic policy, const TrainOptions& options)
      : policy_(std::move(policy)),
        options_(options),
        optimizer_(policy_->parameters(),
                   torch::optim::AdamOptions(options.learning_rate).eps(options.adam_eps)) {}

  int world() const { return comm_ != nullptr ? comm_->world_size() : 1; }

  // zero_grad, backward, (all-reduce,) global norm clip, Adam step at `lr`. Returns false (and
  // takes no step) when the loss or the gradient norm is not finite. Data parallel: `loss` is
  // this rank's share of the global loss, and `extras` (diagnostics of the same kind) are
  // summed over the ranks in the same all-reduce.
  bool GradientStep(const torch::Tensor& loss, double lr, UpdateStats* stats,
                    std::vector<double>* extras = nullptr) {
    const auto t_backward = std::chrono::steady_clock::now();
    if (world() == 1) {
      if (!std::isfinite(loss.item<double>())) {
        stats->finite = false;
        return false;
      }
      optimizer_.zero_grad();
      loss.backward();
    } else {
      optimizer_.zero_grad();
      loss.backward();
      // One flat buffer: every gradient, then the loss and the extras.
      std::vector<torch::Tensor> parts;
      const auto params = policy_->parameters();
      for (const auto& p : params)
        parts.push_back(p.grad().defined() ? p.grad().reshape({-1}) : torch::zeros({p.numel()}));
      std::vector<float> tail{static_cast<float>(loss.item<double>())};
      if (extras != nullptr)
        for (double e : *extras) tail.push_back(static_cast<float>(e));
      parts.push_back(
          torch::from_blob(tail.data(), {static_cast<int64_t>(tail.size())}, torch::kFloat32));
      torch::Tensor flat = torch::cat(parts).contiguous();
      comm_->AllReduceSum(flat);
      int64_t off = 0;
      for (const auto& p : params) {
        const torch::Tensor g = flat.slice(0, off, off + p.numel()).view(p.sizes());
        if (p.grad().defined())
          p.mutable_grad().copy_(g);
        else
          p.mutable_grad() = g.clone();
        off += p.numel();
      }
      const float* t = flat.data_ptr<float>() + off;
      if (extras != nullptr)
        for (size_t k = 0; k < extras->size(); ++k) (*extras)[k] = t[1 + k];
      if (!std::isfinite(t[0])) {
        stats->finite = false;
        return false;
      }
    }
    // A scheduled log std is the trainer's (LogStdAt), not the loss's: no gradient, so Adam
    // (whose moments of it stay 0) leaves it where the trainer set it.
    if (options_.log_std_schedule != "learned" && policy_->log_std().grad().defined())
      policy_->log_std().mutable_grad().zero_();
    const auto t_optimizer = std::chrono::steady_clock::now();
    stats->backward_s += std::chrono::duration<double>(t_optimizer - t_backward).count();
    const double max_norm = options_.max_grad_norm > 0.0 ? options_.max_grad_norm
                                                         : std::numeric_limits<double>::infinity();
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
    stats->optimizer_s +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_optimizer).count();
    return true;
  }

  // The mean over the global batch of a per-sample quantity of which this rank holds `x`
  // (n_global samples in all): x.mean() in a single process.
  torch::Tensor GlobalMean(const torch::Tensor& x, int64_t n_global) const {
    return world() == 1 ? x.mean() : x.sum() / static_cast<double>(n_global);
  }
  // Sum over ranks of a few doubles (identity in a single process).
  void SumOverRanks(std::vector<double>* v) const {
    if (world() == 1 || v->empty()) return;
    torch::Tensor t =
        torch::from_blob(v->data(), {static_cast<int64_t>(v->size())}, torch::kFloat64).clone();
    comm_->AllReduceSum(t);
    std::memcpy(v->data(), t.data_ptr<double>(), v->size() * sizeof(double));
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
            f(b.values(), {n}),           f(b.advantages(), {n}),  f(b.returns(), {n})};
  }
  // (A - mean) / (std + 1e-8) over each of a few global minibatches of n_global samples
  // (unbiased std); advs holds this rank's part of each. Data parallel: the statistics in
  // double from sums over the ranks (one-pass: cancellation matters only for |mean| / std >
  // 1e6), all minibatches in one all-reduce.
  std::vector<torch::Tensor> NormalizeAdvantages(std::vector<torch::Tensor> advs, bool enabled,
                                                 int64_t n_global) const {
    if (!enabled || n_global < 2) return advs;
    if (world() == 1) {
      for (auto& a : advs) a = (a - a.mean()) / (a.std() + 1e-8);
      return advs;
    }
    std::vector<double> s;
    for (const auto& a : advs) {
      const torch::Tensor d = a.to(torch::kFloat64);
      s.push_back(d.sum().item<double>());
      s.push_back(d.pow(2).sum().item<double>());
    }
    SumOverRanks(&s);
    const double n = static_cast<double>(n_global);
    for (size_t k = 0; k < advs.size(); ++k) {
      const double mean = s[2 * k] / n;
      const double var = std::max(0.0, (s[2 * k + 1] - n * mean * mean) / (n - 1.0));
      advs[k] = (advs[k] - mean) / (std::sqrt(var) + 1e-8);
    }
    return advs;
  }

  ActorCritic policy_;
  TrainOptions options_;
  torch::optim::Adam optimizer_;
  Communicator* comm_ = nullptr;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_ALGORITHM_H_
