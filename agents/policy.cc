#include "agents/policy.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/nn/functional/activation.h>
#include <torch/nn/init.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "agents/flat_learner.h"

namespace vsl::agents {
namespace {

constexpr double kLog2 = 0.69314718055994530942;
constexpr double kHalfLog2Pi = 0.91893853320467274178;  // 0.5 * log(2 pi)

// torch::nn::init::orthogonal_ (Saxe et al. 2014: Q of the QR of a Gaussian matrix, signs
// fixed by diag(R)) with the Gaussian drawn by FlatNormalNoise from the default generator:
// torch's normal_ of 16 or more floats runs a per-CPU kernel (AVX2 or not), which made the
// initial weights, and so every training, depend on ATEN_CPU_CAPABILITY (issue 29).
void Orthogonal(torch::Tensor w, double gain) {
  const int64_t rows = w.size(0), cols = w.numel() / rows;
  torch::Tensor g = torch::empty({rows, cols}, torch::kFloat32);
  at::Generator gen = at::detail::getDefaultCPUGenerator();
  FlatNormalNoise(gen, static_cast<int>(rows * cols), g.data_ptr<float>());
  if (rows < cols) g = g.t();
  auto [q, r] = torch::linalg_qr(g);
  q = q * torch::diag(r, 0).sign();
  if (rows < cols) q = q.t();
  w.view_as(q).copy_(q);
  w.mul_(gain);
}

torch::nn::Linear MakeLinear(int in, int out, double gain) {
  torch::nn::Linear l(torch::nn::LinearOptions(in, out));
  torch::NoGradGuard no_grad;
  Orthogonal(l->weight, gain);
  torch::nn::init::zeros_(l->bias);
  return l;
}

}  // namespace

// ---------------------------------------------------------------------------------------
RunningMeanStdImpl::RunningMeanStdImpl(int dim) {
  mean = register_buffer("mean", torch::zeros({dim}, torch::kFloat64));
  var = register_buffer("var", torch::ones({dim}, torch::kFloat64));
  // A tiny prior count (SB3's epsilon) so the first merge is well defined.
  count = register_buffer("count", torch::full({1}, 1e-4, torch::kFloat64));
}

void RunningMeanStdImpl::Update(const torch::Tensor& batch) {
  torch::NoGradGuard no_grad;
  const torch::Tensor x = batch.to(torch::kFloat64).reshape({-1, mean.size(0)});
  const int64_t n = x.size(0);
  if (n == 0) return;
  const torch::Tensor b_mean = x.mean(0);
  const torch::Tensor b_var = x.var(0, /*unbiased=*/false);
  const double b_count = static_cast<double>(n);
  const double c = count.item<double>();
  const double tot = c + b_count;
  const torch::Tensor delta = b_mean - mean;
  // Chan et al.: M2 = M2_a + M2_b + delta^2 * n_a n_b / (n_a + n_b).
  const torch::Tensor m2 = var * c + b_var * b_count + delta.pow(2) * (c * b_count / tot);
  mean.add_(delta * (b_count / tot));
  var.copy_(m2 / tot);
  count.fill_(tot);
}

torch::Tensor RunningMeanStdImpl::mean_f32() const { return mean.to(torch::kFloat32); }
torch::Tensor RunningMeanStdImpl::std_f32() const {
  return torch::sqrt(var + kVarEps).to(torch::kFloat32);
}

torch::Tensor RunningMeanStdImpl::Normalize(const torch::Tensor& obs, double clip) const {
  return torch::clamp((obs - mean_f32()) / std_f32(), -clip, clip);
}

// ---------------------------------------------------------------------------------------
ActorCriticImpl::ActorCriticImpl(int obs_dim, double action_low, double action_high,
                                 const PolicyOptions& options)
    : obs_dim_(obs_dim), low_(action_low), high_(action_high), options_(options) {
  options_.Validate();
  if (obs_dim < 1) throw std::invalid_argument("ActorCritic: obs_dim must be >= 1");
  if (!(action_high > action_low))
    throw std::invalid_argument("ActorCritic: action bounds need high > low");
  const double hidden_gain = std::sqrt(2.0);
  int in = obs_dim;
  for (size_t k = 0; k < options_.hidden_sizes.size(); ++k) {
    const int out = options_.hidden_sizes[k];
    actor_layers_.push_back(
        register_module("actor_l" + std::to_string(k), MakeLinear(in, out, hidden_gain)));
    in = out;
  }
  const int actor_features = in;
  if (!options_.shared_trunk) {
    in = obs_dim;
    for (size_t k = 0; k < options_.hidden_sizes.size(); ++k) {
      const int out = options_.hidden_sizes[k];
      critic_layers_.push_back(
          register_module("critic_l" + std::to_string(k), MakeLinear(in, out, hidden_gain)));
      in = out;
    }
  }
  const int critic_features = options_.shared_trunk ? actor_features : in;
  mean_head_ = register_module("mean_head", MakeLinear(actor_features, 1, 0.01));
  value_head_ = register_module("value_head", MakeLinear(critic_features, 1, 1.0));
  log_std_ = register_parameter("log_std", torch::full({1}, options_.log_std_init));
  obs_rms_ = register_module("obs_rms", RunningMeanStd(obs_dim));
}

torch::Tensor ActorCriticImpl::Trunk(const std::vector<torch::nn::Linear>& layers,
                                     torch::Tensor x) const {
  const bool tanh = options_.activation == "tanh";
  for (const auto& l : layers) {
    x = torch::linear(x, l->weight, l->bias);
    x = tanh ? torch::tanh(x) : torch::relu(x);
  }
  return x;
}

torch::Tensor ActorCriticImpl::NormalizeObs(const torch::Tensor& raw_obs) const {
  return obs_rms_->Normalize(raw_obs.to(torch::kFloat32).reshape({-1, obs_dim_}),
                             options_.obs_clip);
}

void ActorCriticImpl::UpdateObsStats(const torch::Tensor& raw_obs) {
  if (options_.obs_norm) obs_rms_->Update(raw_obs);
}

torch::Tensor ActorCriticImpl::ActionMean(const torch::Tensor& obs_n) {
  return mean_head_->forward(Trunk(actor_layers_, obs_n)).squeeze(-1);
}

torch::Tensor ActorCriticImpl::CriticFeatures(const torch::Tensor& obs_n) {
  return Trunk(options_.shared_trunk ? actor_layers_ : critic_layers_, obs_n);
}

torch::Tensor ActorCriticImpl::Value(const torch::Tensor& obs_n) {
  return value_head_->forward(CriticFeatures(obs_n)).squeeze(-1);
}

torch::Tensor ActorCriticImpl::Squash(const torch::Tensor& u) const {
  const double half = 0.5 * (high_ - low_);
  // The clamp only removes float rounding at saturation (low + 2 half may round above high).
  return torch::clamp(low_ + half * (torch::tanh(u) + 1.0), low_, high_);
}

torch::Tensor ActorCriticImpl::LogOneMinusTanhSq(const torch::Tensor& u) {
  return 2.0 * (kLog2 - u - torch::nn::functional::softplus(-2.0 * u));
}

torch::Tensor ActorCriticImpl::SquashedLogProb(const torch::Tensor& u, const torch::Tensor& mean,
                                               const torch::Tensor& log_std, double low,
                                               double high) {
  const torch::Tensor z = (u - mean) * torch::exp(-log_std);
  const torch::Tensor gauss = -0.5 * z.pow(2) - log_std - kHalfLog2Pi;
  return gauss - std::log(0.5 * (high - low)) - LogOneMinusTanhSq(u);
}

ActResult ActorCriticImpl::Act(const torch::Tensor& obs_n, at::Generator& gen) {
  return Act(obs_n, torch::randn({obs_n.size(0)}, gen, torch::kFloat32));
}

ActResult ActorCriticImpl::Act(const torch::Tensor& obs_n, const torch::Tensor& noise) {
  ActResult r;
  const torch::Tensor mean = ActionMean(obs_n);
  r.raw_action = mean + torch::exp(log_std_) * noise;
  r.action = Squash(r.raw_action);
  r.logp = SquashedLogProb(r.raw_action, mean, log_std_, low_, high_);
  r.value = Value(obs_n);
  return r;
}

EvalResult ActorCriticImpl::Evaluate(const torch::Tensor& obs_n, const torch::Tensor& raw_actions) {
  EvalResult r;
  const torch::Tensor mean = ActionMean(obs_n);
  r.logp = SquashedLogProb(raw_actions, mean, log_std_, low_, high_);
  r.entropy = (0.5 + kHalfLog2Pi + log_std_).expand_as(mean);
  r.value = Value(obs_n);
  return r;
}

torch::Tensor ActorCriticImpl::DeterministicAction(const torch::Tensor& obs_n) {
  return Squash(ActionMean(obs_n));
}

bool AllFinite(const torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  for (const auto& p : module.parameters())
    if (!torch::isfinite(p).all().item<bool>()) return false;
  for (const auto& b : module.buffers())
    if (b.is_floating_point() && !torch::isfinite(b).all().item<bool>()) return false;
  return true;
}

}  // namespace vsl::agents
