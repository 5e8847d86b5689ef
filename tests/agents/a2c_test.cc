// A2C: the paper's TD actor-critic update moves the actor along delta * grad log pi and the
// critic towards the TD target; batched TD(0) learns the toy tracking task.
#include "agents/a2c.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>

#include "agents/checkpoint.h"
#include "agents/toy_env.h"
#include "agents/trainer.h"

namespace vsl::agents {
namespace {

TEST(A2C, TdZeroStepFollowsTheSignOfDelta) {
  torch::manual_seed(1);
  PolicyOptions po;
  po.hidden_sizes = {16};
  ActorCritic p(2, 0.0, 1.0, po);
  TrainOptions o;
  o.algorithm = "a2c";
  o.num_envs = 1;
  o.n_steps = 1;
  o.gae_lambda = 0.0;
  o.learning_rate = 1e-2;
  A2C a2c(p, o);
  const std::vector<float> obs = {0.3f, -0.2f};
  const torch::Tensor obs_t = torch::tensor(obs).reshape({1, 2});
  at::Generator gen = at::detail::createCPUGenerator(3);
  for (float reward : {5.0f, -5.0f}) {
    ActResult act;
    {
      torch::NoGradGuard ng;
      act = p->Act(obs_t, gen);
    }
    RolloutBuffer b(1, 1, 2);
    const float u = act.raw_action.item<float>(), lp = act.logp.item<float>(),
                v = act.value.item<float>();
    const uint8_t term = 1, trunc = 0;  // terminal: TD target = r, delta = r - V(s)
    b.Add(obs.data(), &u, &lp, &v, &reward, &term, &trunc, nullptr);
    const float last = 0.0f;
    b.ComputeReturnsAndAdvantages(&last, 0.99, 0.0);
    ASSERT_NEAR(b.advantages()[0], reward - v, 1e-6);
    const UpdateStats s = a2c.Update(b, o.learning_rate, gen);
    ASSERT_TRUE(s.finite);
    EXPECT_EQ(s.gradient_steps, 1);
    torch::NoGradGuard ng;
    const EvalResult after = p->Evaluate(obs_t, act.raw_action);
    // delta > 0: the taken action becomes more likely; delta < 0: less likely.
    if (reward > 0)
      EXPECT_GT(after.logp.item<float>(), lp);
    else
      EXPECT_LT(after.logp.item<float>(), lp);
    // The critic moves towards the target r.
    EXPECT_LT(std::abs(after.value.item<float>() - reward), std::abs(v - reward));
  }
}

// Batched TD(0) (n_steps = 1, gae_lambda = 0) learns a* (x) on the toy env.
TEST(A2C, LearnsToyTrackingWithTdZero) {
  const std::string dir =
      (std::filesystem::temp_directory_path() / "vsl_a2c_learn_test").string();
  std::filesystem::remove_all(dir);
  ToyEnvOptions eo;
  eo.num_envs = 16;
  TrainSetup s;
  s.train.algorithm = "a2c";
  s.train.num_envs = eo.num_envs;
  s.train.n_steps = 1;
  s.train.gae_lambda = 0.0;
  s.train.gamma = 0.5;
  s.train.learning_rate = 3e-3;
  s.train.lr_schedule = "constant";
  s.train.total_steps = 16 * 600;
  s.train.checkpoint_every_updates = 0;
  s.train.seed = 3;
  s.agent.hidden_sizes = {32};
  s.output.run_dir = dir;
  s.progress = false;
  Trainer trainer(s, [eo](int n, uint64_t, int) {
    ToyEnvOptions e = eo;
    e.num_envs = n;
    return std::make_unique<ToyTrackingVecEnv>(e);
  });
  const TrainOutcome out = trainer.Run(false);
  ASSERT_EQ(out.status, TrainStatus::kCompleted) << out.message;
  CheckpointReader r(out.last_checkpoint);
  ActorCritic p = r.MakePolicy();
  ToyTrackingVecEnv env(eo);
  torch::manual_seed(11);
  const torch::Tensor x = (torch::rand({512, 2}) * 2 - 1) * eo.obs_scale;
  torch::NoGradGuard ng;
  const torch::Tensor a = p->DeterministicAction(p->NormalizeObs(x));
  double err = 0;
  for (int k = 0; k < 512; ++k)
    err += std::abs(a[k].item<double>() - env.Target(x[k].data_ptr<float>()));
  err /= 512 * (eo.action_high - eo.action_low);
  EXPECT_LT(err, 0.05) << "mean |a - a*| / range";
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace vsl::agents
