// PPO-clip: learns the toy tracking task quickly; clipping and the target-KL early stop act.
#include "agents/ppo.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>

#include "agents/checkpoint.h"
#include "agents/toy_env.h"
#include "agents/trainer.h"

namespace vsl::agents {
namespace {

VecEnvFactory ToyFactory(const ToyEnvOptions& eo) {
  return [eo](int n, uint64_t, int) {
    ToyEnvOptions e = eo;
    e.num_envs = n;
    return std::make_unique<ToyTrackingVecEnv>(e);
  };
}

double TrackingError(ActorCritic& p, const ToyEnvOptions& eo) {
  ToyTrackingVecEnv env(eo);
  torch::manual_seed(11);
  const torch::Tensor x = (torch::rand({512, eo.obs_dim}) * 2 - 1) * eo.obs_scale;
  torch::NoGradGuard ng;
  const torch::Tensor a = p->DeterministicAction(p->NormalizeObs(x));
  double err = 0;
  for (int k = 0; k < 512; ++k)
    err += std::abs(a[k].item<double>() - env.Target(x[k].data_ptr<float>()));
  return err / (512 * (eo.action_high - eo.action_low));
}

TEST(PPO, LearnsToyTracking) {
  const std::string dir =
      (std::filesystem::temp_directory_path() / "vsl_ppo_learn_test").string();
  std::filesystem::remove_all(dir);
  ToyEnvOptions eo;
  eo.num_envs = 8;
  eo.terminate_prob = 0.05;  // both episode ends occur
  TrainSetup s;
  s.train.algorithm = "ppo";
  s.train.num_envs = eo.num_envs;
  s.train.n_steps = 16;
  s.train.gamma = 0.5;
  s.train.learning_rate = 3e-3;
  s.train.ppo_epochs = 4;
  s.train.minibatches = 4;
  s.train.total_steps = 128 * 60;
  s.train.checkpoint_every_updates = 0;
  s.train.eval_every_updates = 20;
  s.train.eval_episodes = 2;
  s.agent.hidden_sizes = {32};
  s.output.run_dir = dir;
  s.progress = false;
  Trainer trainer(s, ToyFactory(eo));
  const TrainOutcome out = trainer.Run(false);
  ASSERT_EQ(out.status, TrainStatus::kCompleted) << out.message;
  EXPECT_EQ(out.updates, 60);
  CheckpointReader r(out.last_checkpoint);
  ActorCritic p = r.MakePolicy();
  EXPECT_LT(TrackingError(p, eo), 0.05) << "mean |a - a*| / range";
  // The untrained network is far off.
  torch::manual_seed(5);
  ActorCritic fresh(2, eo.action_low, eo.action_high, s.agent);
  EXPECT_GT(TrackingError(fresh, eo), 0.1);
  EXPECT_TRUE(std::filesystem::exists(dir + "/best.pt"));
  std::filesystem::remove_all(dir);
}

TEST(PPO, TargetKlStopsEpochsEarlyAndClipFractionIsReported) {
  torch::manual_seed(2);
  PolicyOptions po;
  po.hidden_sizes = {16};
  ActorCritic p(2, 0.0, 1.0, po);
  TrainOptions o;
  o.num_envs = 4;
  o.n_steps = 8;
  o.minibatches = 2;
  o.ppo_epochs = 50;
  o.learning_rate = 5e-2;  // large steps: the ratio leaves the clip range quickly
  o.target_kl = 0.01;
  PPO ppo(p, o);
  RolloutBuffer b(8, 4, 2);
  at::Generator gen = at::detail::createCPUGenerator(4);
  torch::NoGradGuard ng;
  for (int t = 0; t < 8; ++t) {
    const torch::Tensor obs = torch::randn({4, 2});
    const ActResult a = p->Act(obs, gen);
    const torch::Tensor r = -(a.action - 0.8).pow(2);
    const std::vector<uint8_t> no(4, 0);
    b.Add(obs.data_ptr<float>(), a.raw_action.data_ptr<float>(), a.logp.data_ptr<float>(),
          a.value.data_ptr<float>(), r.contiguous().data_ptr<float>(), no.data(), no.data(),
          nullptr);
  }
  const std::vector<float> last(4, 0.0f);
  b.ComputeReturnsAndAdvantages(last.data(), 0.9, 0.95);
  torch::AutoGradMode grad(true);
  const UpdateStats s = ppo.Update(b, o.learning_rate, gen);
  ASSERT_TRUE(s.finite);
  EXPECT_LT(s.gradient_steps, 50 * 2);
  EXPECT_GE(s.gradient_steps, 2);
  EXPECT_GT(s.approx_kl, 0.0);
  EXPECT_GE(s.clip_fraction, 0.0);
  EXPECT_LE(s.clip_fraction, 1.0);
}

}  // namespace
}  // namespace vsl::agents
