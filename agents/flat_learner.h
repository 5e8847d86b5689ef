// PPO's update (agents/ppo.h) written out by hand for the ActorCritic's small MLPs (issue 29
// item 3): at 13-64-64 and minibatches of 180 LibTorch's per-op dispatch and autograd cost
// more than the arithmetic, so the forward, the backward of the loss, the global gradient-
// norm clip and Adam run here on flat float buffers (PufferLib-style), reading and writing
// the policy's parameter tensors and the torch Adam state in place. Checkpoints, the archive
// and the TorchScript export therefore stay what they are (agents/archive.h, export.h).
//
// The maths is agents/policy.h's and ppo.h's:
//   h_l = act(W_l h_{l-1} + b_l) (tanh | relu), mu = w_mu . h_L + b_mu, V = w_V . g_L + b_V,
//   z = (u - mu) e^{-log sigma}, log pi = -z^2/2 - log sigma - log(2 pi)/2 - log((hi-lo)/2)
//   - log(1 - tanh^2 u), r = exp(log pi - log pi_old),
//   L = mean(max(-A r, -A clip(r, 1-eps, 1+eps))) - c_H H + c_V 0.5 mean((V - R)^2) (or its
//   clipped form), with dL/dmu = (dL/dlog pi) z e^{-log sigma}, dL/dlog sigma = sum (dL/dlog
//   pi)(z^2 - 1) - c_H, and torch's conventions at the kinks (max: half the gradient to each
//   side at a tie; clamp: gradient inside [min, max] inclusive). clip_grad_norm_ (coefficient
//   min(1, max_norm / (norm + 1e-6))) and Adam (Kingma & Ba 2015, torch's form: bias-
//   corrected step lr / (1 - b1^t), denominator sqrt(v) / sqrt(1 - b2^t) + eps) as LibTorch.
//
// Bits: every matrix product is vectorised over an independent dimension only (samples for
// the forward and the input gradients, input features for the weight gradients) and keeps
// every sum in one sequential order; tanh is computed here (float, exp by range reduction and
// a fixed polynomial), not by libm or LibTorch's per-CPU kernels; the project builds with
// -ffp-contract=off. So the same inputs give the same bits on every x86-64 CPU and ISA path.
// With train.threads > 1 the actor's and the critic's forward and backward run as two tasks
// (separate trunks only): disjoint memory, the same operations, so the same bits at any
// thread count. Against LibTorch the results agree to rounding (tests/agents/flat_learner_test.cc
// states the tolerance), not bit for bit.
#ifndef VSL_AGENTS_FLAT_LEARNER_H_
#define VSL_AGENTS_FLAT_LEARNER_H_

#include <tbb/task_arena.h>
#include <torch/optim/adam.h>
#include <torch/types.h>

#include <memory>
#include <string>
#include <vector>

#include "agents/algorithm.h"
#include "agents/options.h"
#include "agents/policy.h"
#include "agents/rollout_buffer.h"

namespace vsl::agents {

// tanh(x) in float (within 3 ulp of libm's), the same bits on every CPU (exp(2|x|) - 1 by
// Cody-Waite range reduction and a degree-7 Taylor polynomial of expm1 on |r| <= ln2/2; tanh = e/(e
// + 2)).
float FlatTanh(float x);
// log(x), x > 0, and exp(y) in double by +, -, *, / and exact frexp/ldexp only (the same bits
// on every CPU, unlike libm's FMA variants): log by 2 atanh((m - 1)/(m + 1)) to s^23 on m in
// [sqrt(1/2), sqrt(2)); exp by Cody-Waite reduction and Taylor to r^13 (both < 1e-16 relative).
double FlatLogD(double x);
double FlatExpD(double y);
// log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)) (agents/policy.h), softplus with torch's
// threshold 20, in double from FlatLogD/FlatExpD, rounded to float.
float FlatLogOneMinusTanhSq(float u);
// n standard normal floats from `gen` (the rollout's noise with the flat learner): Marsaglia's
// polar method (Marsaglia & Bray 1964) on uniforms (random64() >> 11) 2^-53 drawn from gen's
// mt19937, both normals of a pair used in order (the last one of an odd n is dropped); not
// torch::randn's stream, whose float kernel is per CPU (AVX2 or not) from 16 numbers up.
void FlatNormalNoise(at::Generator& gen, int n, float* out);
// RunningMeanStdImpl::Update and Normalize (agents/policy.h) on a raw [n, dim] float array:
// the batch's mean and biased variance in double, two passes in sample order, then Chan et
// al.'s merge as there; Normalize as torch computes it elementwise (exact IEEE operations).
void FlatUpdateObsStats(RunningMeanStdImpl* rms, const float* raw, int n);
void FlatNormalizeObs(const RunningMeanStdImpl& rms, double clip, const float* raw, int n,
                      float* out);

class FlatPpoLearner {
 public:
  // "" when this learner runs `policy` under `options` in a run of `world` ranks, else why
  // not (the trainer then keeps the LibTorch update).
  static std::string Unsupported(const ActorCriticImpl& policy, const TrainOptions& options,
                                 int world);
  FlatPpoLearner(ActorCritic policy, torch::optim::Adam* optimizer, const TrainOptions& options);
  // What PPO::Update does (the same generator draws: one randperm per epoch).
  UpdateStats Update(const RolloutBuffer& buffer, double learning_rate, at::Generator& gen);
  // The flat forward of n normalized observations (row-major [n, obs_dim]): mu(s) and V(s).
  void Predict(const float* obs_n, int n, float* mu, float* value);
  // The rollout's and the evaluation's forward on n normalized observations (issue 29): what
  // ActorCriticImpl::Act(obs_n, noise) and DeterministicAction compute, u = mu + sigma noise,
  // a = clamp(low + (high - low)/2 (tanh u + 1), low, high), log pi as in Update, V(s); with
  // FlatTanh/FlatExp/FlatLogOneMinusTanhSq, so the same bits on every CPU. One learner per
  // batch size keeps its workspaces (no allocation after the first call).
  void Act(const float* obs_n, const float* noise, int n, float* u, float* action, float* logp,
           float* value);
  void DeterministicAction(const float* obs_n, int n, float* action);

 private:
  struct Dense {
    float* w;  // [out, in] row-major (torch's Linear weight)
    float* b;  // [out]
    int in, out;
    size_t gw, gb;  // offsets of their gradients in grad_
  };
  struct Trunk {
    std::vector<Dense> layers;
    // Per layer l: activations [out_l, np] feature-major, and the layer's input transposed
    // [np, in_l] (for the weight gradient), and the gradient w.r.t. the layer's output.
    std::vector<std::vector<float>> act, in_t, grad;
  };
  void Bind();
  float LogHalfRange() const;  // log((high - low)/2)
  void Squash(const float* u, int n, float* action);
  void Reserve(int mb);  // workspaces for minibatches of mb samples
  void Forward(Trunk* t, const float* x0, int n);
  // Back-propagates d(output of the last layer) held in t->grad.back(); accumulates grad_.
  void Backward(Trunk* t, const float* x0_t, int n);
  bool Step(double lr, UpdateStats* stats);
  // f and g (disjoint memory) one after the other, or as two tasks with train.threads > 1.
  template <typename F, typename G>
  void Both(const F& f, const G& g);

  ActorCritic policy_;
  torch::optim::Adam* optimizer_;
  std::unique_ptr<tbb::task_arena> arena_;  // two threads when train.threads > 1
  TrainOptions options_;
  bool tanh_;
  int obs_dim_, np_ = 0;               // np_: the minibatch padded to a multiple of 16
  std::vector<torch::Tensor> params_;  // policy->parameters(), in order
  std::vector<size_t> offset_;         // of each in grad_
  std::vector<float> grad_, wt_;       // gradients; a transposed weight
  Trunk actor_, critic_;
  Dense mean_head_{}, value_head_{};
  float* log_std_ = nullptr;
  size_t g_log_std_ = 0;
  std::vector<float> x0_, x0_t_, mu_, v_, dmu_, dv_, lcorr_;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_FLAT_LEARNER_H_
