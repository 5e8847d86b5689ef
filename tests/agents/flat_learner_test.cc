// The hand-written PPO learner (agents/flat_learner.h) against LibTorch's autograd update
// (train.learner = "libtorch", the reference): one update from the same state gives the same
// parameters and Adam state to a stated tolerance, consumes the generator alike, repeats bit
// for bit, and the TorchScript export of its result acts as its own forward does.
#include "agents/flat_learner.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "agents/export.h"
#include "agents/ppo.h"

namespace vsl::agents {
namespace {

constexpr int kObs = 13, kEnvs = 16, kSteps = 45;  // the default run's shapes: mb = 180

TEST(FlatTanh, WithinThreeUlpOfLibmOddAndSaturating) {
  float worst = 0.0f;
  for (float x = -12.0f; x <= 12.0f; x += 0.000731f) {
    const float want = std::tanh(x), got = FlatTanh(x);
    const float ulp = std::nextafter(std::fabs(want), 2.0f) - std::fabs(want);
    worst = std::max(worst, std::fabs(got - want) / ulp);
    ASSERT_EQ(FlatTanh(-x), -got) << x;
  }
  EXPECT_LE(worst, 3.0f);
  for (float x : {1e-30f, 1e-7f, 3e-4f}) EXPECT_NEAR(FlatTanh(x), x, x * 1e-6f);
  EXPECT_EQ(FlatTanh(50.0f), 1.0f);
  EXPECT_EQ(FlatTanh(-std::numeric_limits<float>::infinity()), -1.0f);
  EXPECT_TRUE(std::isnan(FlatTanh(std::nanf(""))));
}

struct Case {
  const char* name;
  const char* activation;
  bool shared;
  double clip_vf;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class FlatLearnerTest : public ::testing::TestWithParam<Case> {
 protected:
  PolicyOptions Agent() const {
    PolicyOptions po;
    po.activation = GetParam().activation;
    po.shared_trunk = GetParam().shared;
    return po;
  }
  TrainOptions Train(const std::string& learner) const {
    TrainOptions o;  // the defaults: 10 epochs x 4 minibatches, clip 0.2, max_grad_norm 0.5
    o.num_envs = kEnvs;
    o.n_steps = kSteps;
    o.clip_range_vf = GetParam().clip_vf;
    o.learner = learner;
    return o;
  }
  // A rollout of the policy on random observations (ratio 1 at the start, as in training).
  void Fill(ActorCritic& p, RolloutBuffer* b) {
    at::Generator gen = at::detail::createCPUGenerator(3);
    torch::NoGradGuard ng;
    torch::manual_seed(4);
    for (int t = 0; t < kSteps; ++t) {
      const torch::Tensor obs = torch::randn({kEnvs, kObs}) * 2.0;
      const ActResult a = p->Act(obs, gen);
      const torch::Tensor r = -(a.action - 0.07).pow(2) * 100.0 + 0.1 * torch::randn({kEnvs});
      std::vector<uint8_t> term(kEnvs, 0), trunc(kEnvs, 0);
      if (t % 7 == 6) term[t % kEnvs] = 1;
      b->Add(obs.data_ptr<float>(), a.raw_action.data_ptr<float>(), a.logp.data_ptr<float>(),
             a.value.data_ptr<float>(), r.contiguous().data_ptr<float>(), term.data(), trunc.data(),
             nullptr);
    }
    const std::vector<float> last(kEnvs, 0.5f);
    b->ComputeReturnsAndAdvantages(last.data(), 0.99, 0.95);
  }
  ActorCritic Fresh() const {
    torch::manual_seed(7);
    return ActorCritic(kObs, 0.02, 0.12, Agent());
  }
};

TEST_P(FlatLearnerTest, OneUpdateMatchesTheLibTorchReference) {
  ActorCritic ref = Fresh(), flat = Fresh();
  RolloutBuffer b(kSteps, kEnvs, kObs);
  Fill(ref, &b);
  PPO ref_ppo(ref, Train("libtorch")), flat_ppo(flat, Train("flat"));
  at::Generator g1 = at::detail::createCPUGenerator(9), g2 = at::detail::createCPUGenerator(9);
  const double lr = 3e-4;
  const UpdateStats sr = ref_ppo.Update(b, lr, g1);
  const UpdateStats sf = flat_ppo.Update(b, lr, g2);
  EXPECT_FALSE(ref_ppo.used_flat_learner());
  ASSERT_TRUE(flat_ppo.used_flat_learner());
  ASSERT_TRUE(sr.finite && sf.finite);
  EXPECT_EQ(sf.gradient_steps, sr.gradient_steps);
  EXPECT_EQ(sf.gradient_steps, 40);
  // The stated tolerance: after 40 Adam steps at lr 3e-4 every parameter agrees within 2% of
  // one step's size (lr), the statistics within 1e-4 relative. Differences are float rounding
  // only (sum orders, tanh within 3 ulp); a wrong derivative moves parameters by ~lr per step.
  const auto pr = ref->parameters(), pf = flat->parameters();
  ASSERT_EQ(pr.size(), pf.size());
  double worst = 0.0;
  for (size_t k = 0; k < pr.size(); ++k)
    worst = std::max(worst, (pr[k] - pf[k]).abs().max().item<double>());
  EXPECT_LE(worst, 0.02 * lr) << "largest parameter difference";
  // And the update did move them (by up to 40 lr).
  const ActorCritic init = Fresh();
  EXPECT_GT((pf[0] - init->parameters()[0]).abs().max().item<double>(), 10 * lr);
  EXPECT_NEAR(sf.policy_loss, sr.policy_loss, 1e-4 * std::fabs(sr.policy_loss) + 1e-7);
  EXPECT_NEAR(sf.value_loss, sr.value_loss, 1e-4 * std::fabs(sr.value_loss));
  EXPECT_NEAR(sf.approx_kl, sr.approx_kl, 1e-3 * sr.approx_kl + 1e-8);
  EXPECT_NEAR(sf.grad_norm, sr.grad_norm, 1e-3 * sr.grad_norm);
  EXPECT_NEAR(sf.entropy, sr.entropy, 1e-6);
  // The Adam state is torch's own (checkpoints save it): one entry per parameter, 40 steps,
  // moments within rounding of the reference's.
  ASSERT_EQ(flat_ppo.optimizer().state().size(), pf.size());
  for (size_t k = 0; k < pf.size(); ++k) {
    const auto key = c10::guts::to_string(pf[k].unsafeGetTensorImpl());
    const auto key_r = c10::guts::to_string(pr[k].unsafeGetTensorImpl());
    auto& sf_k = static_cast<torch::optim::AdamParamState&>(*flat_ppo.optimizer().state().at(key));
    auto& sr_k = static_cast<torch::optim::AdamParamState&>(*ref_ppo.optimizer().state().at(key_r));
    EXPECT_EQ(sf_k.step(), 40);
    const double scale = sr_k.exp_avg().abs().max().item<double>();
    EXPECT_LE((sf_k.exp_avg() - sr_k.exp_avg()).abs().max().item<double>(), 0.01 * scale + 1e-9)
        << k;
  }
  // The generator advanced alike (one randperm per epoch on both paths).
  EXPECT_TRUE(
      torch::equal(torch::randperm(50, g1, torch::kLong), torch::randperm(50, g2, torch::kLong)));
}

TEST_P(FlatLearnerTest, RepeatsBitForBitAndTheExportActsAsItsForward) {
  RolloutBuffer b(kSteps, kEnvs, kObs);
  std::vector<std::vector<float>> runs;
  ActorCritic last{nullptr};
  for (int rep = 0; rep < 2; ++rep) {
    ActorCritic p = Fresh();
    if (rep == 0) Fill(p, &b);
    PPO ppo(p, Train("flat"));
    at::Generator g = at::detail::createCPUGenerator(9);
    ASSERT_TRUE(ppo.Update(b, 3e-4, g).finite);
    std::vector<float> flat;
    for (const auto& t : p->parameters())
      flat.insert(flat.end(), t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
    runs.push_back(flat);
    last = p;
  }
  ASSERT_EQ(runs[0].size(), runs[1].size());
  EXPECT_EQ(std::memcmp(runs[0].data(), runs[1].data(), runs[0].size() * sizeof(float)), 0);

  // The exported TorchScript (LibTorch's forward) against the flat forward of the same
  // network: actions agree within 1e-6 veh/m (float rounding of two forwards).
  ExportInput in;
  in.policy = last.ptr();
  for (int k = 0; k < kObs; ++k) in.obs_positions_m.push_back(-100.0 * (kObs - k));
  in.rho_b_min = 0.02;
  in.rho_b_max = 0.12;
  in.config = "# test";
  in.created_by = "flat_learner_test";
  const std::string path = (std::filesystem::temp_directory_path() /
                            (std::string("vsl_flat_") + GetParam().name + ".pt"))
                               .string();
  TorchScriptExporter().Export(in, path);
  torch::jit::Module m = torch::jit::load(path);
  torch::manual_seed(12);
  const torch::Tensor obs = torch::randn({37, kObs}) * 3.0;
  const torch::Tensor got = m.forward({obs}).toTensor().squeeze(1);
  torch::Tensor obs_n;
  {
    torch::NoGradGuard ng;
    obs_n = last->NormalizeObs(obs).contiguous();
  }
  FlatPpoLearner learner(last, nullptr, Train("flat"));
  std::vector<float> mu(37), v(37);
  learner.Predict(obs_n.data_ptr<float>(), 37, mu.data(), v.data());
  torch::NoGradGuard ng;
  const torch::Tensor mine = last->Squash(torch::from_blob(mu.data(), {37}, torch::kFloat32));
  EXPECT_LE((got - mine).abs().max().item<double>(), 1e-6);
  const torch::Tensor v_ref = last->Value(obs_n);
  EXPECT_LE((v_ref - torch::from_blob(v.data(), {37}, torch::kFloat32)).abs().max().item<double>(),
            1e-5 * (1.0 + v_ref.abs().max().item<double>()));
  std::filesystem::remove(path);
}

// The double log/exp the flat forward builds on: within 2 ulp of libm's on a wide range.
TEST(FlatMath, LogAndExpAgreeWithLibm) {
  for (double x = 1e-300; x < 1e300; x *= 1.37) {
    const double want = std::log(x);
    EXPECT_NEAR(FlatLogD(x), want, 4e-16 * std::fabs(want) + 1e-300) << x;
  }
  for (double y = -700.0; y <= 700.0; y += 0.731) {
    const double want = std::exp(y);
    EXPECT_NEAR(FlatExpD(y), want, 4e-16 * want) << y;
  }
  EXPECT_EQ(FlatLogD(1.0), 0.0);
  EXPECT_EQ(FlatExpD(0.0), 1.0);
  // log(1 - tanh^2 u) against the long-double form, within one float rounding (and finite
  // where 1 - tanh^2 rounds to 0).
  for (float u = -60.0f; u <= 60.0f; u += 0.0137f) {
    const long double x = -2.0L * u;
    const long double ref = 2.0L * (0.69314718055994530942L - u - (x > 20 ? x : log1pl(expl(x))));
    EXPECT_NEAR(FlatLogOneMinusTanhSq(u), static_cast<float>(ref),
                2e-7 * std::fabs(static_cast<double>(ref)) + 1e-7)
        << u;
  }
}

// The polar method's noise: repeatable from the generator's state, and standard normal
// (moments of 40000 draws within 4 standard errors; the seed is fixed, so this is exact).
TEST(FlatMath, NormalNoiseIsStandardAndRepeatable) {
  constexpr int kN = 40000;
  at::Generator g1 = at::detail::createCPUGenerator(5), g2 = at::detail::createCPUGenerator(5);
  std::vector<float> a(kN), b(kN);
  FlatNormalNoise(g1, kN, a.data());
  for (int i = 0; i < kN; i += 7) FlatNormalNoise(g2, std::min(7, kN - i), b.data() + i);
  double m = 0, m2 = 0, m4 = 0;
  for (float z : a) {
    m += z;
    m2 += static_cast<double>(z) * z;
    m4 += static_cast<double>(z) * z * z * z;
  }
  m /= kN;
  m2 /= kN;
  m4 /= kN;
  EXPECT_LT(std::fabs(m), 4.0 / std::sqrt(kN));
  EXPECT_LT(std::fabs(m2 - 1.0), 4.0 * std::sqrt(2.0 / kN));
  EXPECT_LT(std::fabs(m4 - 3.0), 4.0 * std::sqrt(96.0 / kN));
  // Drawn 7 at a time the stream differs (a pair's second normal is dropped at odd counts),
  // so only the first pairs agree; the same call sequence repeats bit for bit.
  EXPECT_EQ(a[0], b[0]);
  EXPECT_EQ(a[5], b[5]);
  at::Generator g3 = at::detail::createCPUGenerator(5);
  std::vector<float> c(kN);
  FlatNormalNoise(g3, kN, c.data());
  EXPECT_EQ(a, c);
}

// The rollout's forward (normaliser, MLP, sample, log-prob, squash, value) against
// ActorCriticImpl's LibTorch one. Tolerance: u and the actions within 1e-6 of the action
// range's scale, V within 1e-5 relative, log pi within 2e-5 relative (the Gaussian term's
// z^2 and the tanh correction differ by float rounding only: tanh within 3 ulp, sum orders).
TEST_P(FlatLearnerTest, TheRolloutForwardMatchesLibTorch) {
  ActorCritic p = Fresh();
  torch::NoGradGuard ng;
  torch::manual_seed(11);
  const torch::Tensor raw1 = torch::randn({kEnvs, kObs}) * 3.0 + 1.0;
  const torch::Tensor raw2 = torch::randn({kEnvs, kObs}) * 0.5 - 2.0;
  // Normaliser: the flat merge on a copy of the statistics.
  RunningMeanStd flat_rms(kObs);
  for (const auto& r : {raw1, raw2}) {
    p->UpdateObsStats(r);
    FlatUpdateObsStats(flat_rms.get(), r.data_ptr<float>(), kEnvs);
  }
  const auto& rms = p->obs_rms();
  EXPECT_LE((flat_rms->mean - rms->mean).abs().max().item<double>(), 1e-12);
  EXPECT_LE(((flat_rms->var - rms->var) / rms->var).abs().max().item<double>(), 1e-12);
  EXPECT_EQ(flat_rms->count.item<double>(), rms->count.item<double>());
  const torch::Tensor obs_n = p->NormalizeObs(raw2 * 40.0).contiguous();  // some clipped
  std::vector<float> flat_obs_n(static_cast<size_t>(kEnvs) * kObs);
  const torch::Tensor raw3 = (raw2 * 40.0).contiguous();
  FlatNormalizeObs(*rms, p->options().obs_clip, raw3.data_ptr<float>(), kEnvs, flat_obs_n.data());
  EXPECT_EQ(std::memcmp(flat_obs_n.data(), obs_n.data_ptr<float>(), flat_obs_n.size() * 4), 0)
      << "the same elementwise IEEE operations";
  EXPECT_EQ(obs_n.abs().max().item<float>(), static_cast<float>(p->options().obs_clip));
  // Act with the same noise, larger than usual to reach the squash's saturation.
  const torch::Tensor obs_a = p->NormalizeObs(raw1).contiguous();
  const torch::Tensor noise = (torch::randn({kEnvs}) * 30.0).contiguous();
  const ActResult ref = p->Act(obs_a, noise);
  const torch::Tensor det = p->DeterministicAction(obs_a);
  FlatPpoLearner flat(p, nullptr, Train("flat"));
  std::vector<float> u(kEnvs), a(kEnvs), lp(kEnvs), v(kEnvs), d(kEnvs);
  flat.Act(obs_a.data_ptr<float>(), noise.data_ptr<float>(), kEnvs, u.data(), a.data(), lp.data(),
           v.data());
  flat.DeterministicAction(obs_a.data_ptr<float>(), kEnvs, d.data());
  const double range = 0.12 - 0.02;
  for (int i = 0; i < kEnvs; ++i) {
    EXPECT_NEAR(u[i], ref.raw_action[i].item<float>(), 1e-6 * (1.0 + std::fabs(u[i]))) << i;
    EXPECT_NEAR(a[i], ref.action[i].item<float>(), 1e-6 * range) << i;
    EXPECT_GE(a[i], 0.02f);
    EXPECT_LE(a[i], 0.12f);
    EXPECT_NEAR(d[i], det[i].item<float>(), 1e-6 * range) << i;
    const double want_lp = ref.logp[i].item<double>();
    EXPECT_NEAR(lp[i], want_lp, 2e-5 * (1.0 + std::fabs(want_lp))) << i;
    const double want_v = ref.value[i].item<double>();
    EXPECT_NEAR(v[i], want_v, 1e-5 * (1.0 + std::fabs(want_v))) << i;
  }
}

INSTANTIATE_TEST_SUITE_P(Nets, FlatLearnerTest,
                         ::testing::Values(Case{"tanh_separate", "tanh", false, 0.0},
                                           Case{"relu_shared", "relu", true, 0.0},
                                           Case{"tanh_vclip", "tanh", false, 0.2}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(FlatLearner, SaysWhatItDoesNotRun) {
  PolicyOptions po;
  ActorCritic p(3, 0.0, 1.0, po);
  TrainOptions o;
  EXPECT_EQ(FlatPpoLearner::Unsupported(*p, o, 1), "");
  EXPECT_NE(FlatPpoLearner::Unsupported(*p, o, 2).find("distributed"), std::string::npos);
  o.algorithm = "a2c";
  EXPECT_NE(FlatPpoLearner::Unsupported(*p, o, 1).find("a2c"), std::string::npos);
  po.hidden_sizes = {};
  ActorCritic linear(3, 0.0, 1.0, po);
  o.algorithm = "ppo";
  EXPECT_NE(FlatPpoLearner::Unsupported(*linear, o, 1).find("hidden_sizes"), std::string::npos);
}

}  // namespace
}  // namespace vsl::agents
