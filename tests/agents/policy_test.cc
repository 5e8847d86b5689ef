// ActorCritic: squashed-Gaussian density (numeric change of variables), bounds, stable
// log-prob, running normalization, architecture options.
#include "agents/policy.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "src/util/blas.h"

namespace vsl::agents {
namespace {

double NormalCdf(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

// p_A(a) from the change-of-variables formula vs. the probability of a small interval
// [a - h, a + h] computed from the Gaussian CDF of u = atanh(2 (a - low)/(high - low) - 1).
// In a process with LibTorch loaded (which names libblas.so.3 itself), the policy's matrix
// products land in the owned serial OpenBLAS with the pinned kernel (src/util/blas.h).
TEST(OwnedBlas, LibTorchsSgemmIsTheSerialOpenBlasWithThePinnedKernel) {
  if (ExpectedBlasLibrary().empty()) GTEST_SKIP() << "built with -DVSL_OWN_BLAS=OFF";
  const torch::Tensor a = torch::ones({64, 13});
  const torch::Tensor b = torch::ones({13, 64});
  EXPECT_EQ(torch::mm(a, b).sum().item<float>(), 13.0f * 64 * 64);  // a call through sgemm_
  const BlasInfo info = QueryBlas();
  EXPECT_EQ(BlasMismatch(info), "") << info.config;
}

TEST(SquashedGaussian, LogProbMatchesNumericChangeOfVariables) {
  const double low = 0.02, high = 0.12, mu = 0.3, log_std = -0.4, sigma = std::exp(log_std);
  auto u_of = [&](double a) { return std::atanh(2.0 * (a - low) / (high - low) - 1.0); };
  for (double a : {0.021, 0.03, 0.05, 0.07, 0.1, 0.119}) {
    const double h = 1e-6;
    const double p_numeric =
        (NormalCdf((u_of(a + h) - mu) / sigma) - NormalCdf((u_of(a - h) - mu) / sigma)) / (2 * h);
    const torch::Tensor u = torch::full({1}, u_of(a), torch::kFloat64);
    const torch::Tensor lp =
        ActorCriticImpl::SquashedLogProb(u, torch::full({1}, mu, torch::kFloat64),
                                         torch::full({1}, log_std, torch::kFloat64), low, high);
    EXPECT_NEAR(std::exp(lp.item<double>()) / p_numeric, 1.0, 1e-4) << "a = " << a;
  }
}

TEST(SquashedGaussian, DensityIntegratesToOne) {
  const double low = 0.0, high = 2.0;
  const int n = 200001;
  // Integrate p_A over [low, high] with the midpoint rule in a.
  const torch::Tensor a = torch::linspace(low, high, n + 1, torch::kFloat64);
  const torch::Tensor mid = 0.5 * (a.slice(0, 1) + a.slice(0, 0, n));
  const torch::Tensor u = torch::atanh(2.0 * (mid - low) / (high - low) - 1.0);
  const torch::Tensor lp =
      ActorCriticImpl::SquashedLogProb(u, torch::full({1}, -0.5, torch::kFloat64),
                                       torch::full({1}, 0.0, torch::kFloat64), low, high);
  const double integral = (torch::exp(lp) * ((high - low) / n)).sum().item<double>();
  EXPECT_NEAR(integral, 1.0, 1e-4);
}

TEST(SquashedGaussian, LogOneMinusTanhSquaredIsStable) {
  const torch::Tensor u = torch::tensor({-40.0f, -5.0f, 0.0f, 3.0f, 40.0f});
  const torch::Tensor l = ActorCriticImpl::LogOneMinusTanhSq(u);
  EXPECT_TRUE(torch::isfinite(l).all().item<bool>());
  EXPECT_NEAR(l[2].item<float>(), 0.0f, 1e-6);
  EXPECT_NEAR(l[3].item<float>(), std::log(1.0 - std::pow(std::tanh(3.0), 2)), 1e-5);
  // For large |u|: log(1 - tanh^2 u) ~ log 4 - 2|u|.
  EXPECT_NEAR(l[4].item<float>(), std::log(4.0) - 80.0, 1e-3);
  EXPECT_NEAR(l[0].item<float>(), std::log(4.0) - 80.0, 1e-3);
}

TEST(ActorCritic, ActionsRespectBoundsAndLogProbIsConsistent) {
  torch::manual_seed(0);
  PolicyOptions o;
  o.log_std_init = 1.5;  // wide: many samples saturate the tanh
  ActorCritic p(3, 0.02, 0.12, o);
  at::Generator gen = at::detail::createCPUGenerator(1);
  const torch::Tensor obs = p->NormalizeObs(torch::randn({4096, 3}) * 50.0);
  torch::NoGradGuard ng;
  const ActResult r = p->Act(obs, gen);
  EXPECT_GE(r.action.min().item<float>(), 0.02f);
  EXPECT_LE(r.action.max().item<float>(), 0.12f);
  EXPECT_TRUE(torch::isfinite(r.logp).all().item<bool>());
  const EvalResult e = p->Evaluate(obs, r.raw_action);
  EXPECT_TRUE(torch::allclose(e.logp, r.logp));
  const torch::Tensor det = p->DeterministicAction(obs);
  EXPECT_GE(det.min().item<float>(), 0.02f);
  EXPECT_LE(det.max().item<float>(), 0.12f);
  EXPECT_TRUE(torch::allclose(det, p->Squash(p->ActionMean(obs))));
  // Entropy is the pre-squash Gaussian's: 0.5 + 0.5 log(2 pi) + log sigma.
  EXPECT_NEAR(e.entropy[0].item<float>(), 0.5 + 0.5 * std::log(2 * M_PI) + 1.5, 1e-5);
  // Same generator state -> same samples.
  at::Generator g1 = at::detail::createCPUGenerator(7), g2 = at::detail::createCPUGenerator(7);
  EXPECT_TRUE(torch::equal(p->Act(obs, g1).raw_action, p->Act(obs, g2).raw_action));
}

TEST(RunningMeanStd, BatchedMergeMatchesDirectMoments) {
  torch::manual_seed(3);
  RunningMeanStd rms(2);
  std::vector<torch::Tensor> parts;
  for (int n : {1, 7, 100, 3, 500}) {
    torch::Tensor x =
        torch::randn({n, 2}) * torch::tensor({3.0f, 0.5f}) + torch::tensor({10.0f, -2.0f});
    rms->Update(x);
    parts.push_back(x);
  }
  const torch::Tensor all = torch::cat(parts).to(torch::kFloat64);
  EXPECT_TRUE(torch::allclose(rms->mean, all.mean(0), 1e-5, 1e-5));
  EXPECT_TRUE(torch::allclose(rms->var, all.var(0, false), 1e-4, 1e-5));
  EXPECT_NEAR(rms->count.item<double>(), 611.0, 1e-3);
  const torch::Tensor n = rms->Normalize(all.to(torch::kFloat32), 5.0);
  EXPECT_NEAR(n.mean().item<float>(), 0.0f, 1e-3);
  EXPECT_LE(n.abs().max().item<float>(), 5.0f);
}

TEST(ActorCritic, ObsNormCanBeDisabled) {
  PolicyOptions o;
  o.obs_norm = false;
  ActorCritic p(2, 0, 1, o);
  p->UpdateObsStats(torch::full({4, 2}, 100.0f));
  EXPECT_EQ(p->obs_rms()->mean.abs().sum().item<double>(), 0.0);
}

TEST(ActorCritic, ArchitectureOptions) {
  PolicyOptions o;
  o.hidden_sizes = {8, 4};
  o.shared_trunk = true;
  o.activation = "relu";
  ActorCritic shared(3, 0, 1, o);
  EXPECT_EQ(shared->actor_layers().size(), 2u);
  EXPECT_TRUE(shared->critic_layers().empty());
  o.shared_trunk = false;
  ActorCritic separate(3, 0, 1, o);
  EXPECT_EQ(separate->critic_layers().size(), 2u);
  // params: actor 3*8+8 + 8*4+4 = 68, critic the same, heads 5 + 5, log_std 1
  int64_t n = 0;
  for (const auto& t : separate->parameters()) n += t.numel();
  EXPECT_EQ(n, 68 + 68 + 5 + 5 + 1);
  o.hidden_sizes = {};
  ActorCritic linear(3, 0, 1, o);
  EXPECT_EQ(linear->Value(torch::zeros({2, 3})).sizes(), (std::vector<int64_t>{2}));
  EXPECT_THROW(ActorCritic(3, 1.0, 1.0, o), std::invalid_argument);
}

}  // namespace
}  // namespace vsl::agents
