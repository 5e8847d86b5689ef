// The toy VecEnv used by the learning tests: contract (seeds, truncation, autoreset) and
// exact save/load.
#include "agents/toy_env.h"

#include <gtest/gtest.h>

namespace vsl::agents {
namespace {

TEST(ToyTrackingVecEnv, SeedsEnvIWithSeedPlusI) {
  ToyEnvOptions o;
  o.num_envs = 3;
  ToyTrackingVecEnv a(o), b(o);
  std::vector<float> oa, ob;
  a.Reset(10, &oa);
  b.Reset(11, &ob);
  // env 1 of seed 10 is env 0 of seed 11
  EXPECT_EQ(oa[2], ob[0]);
  EXPECT_EQ(oa[3], ob[1]);
}

TEST(ToyTrackingVecEnv, TruncatesWithFinalObsAndAutoresets) {
  ToyEnvOptions o;
  o.num_envs = 2;
  o.max_episode_steps = 3;
  ToyTrackingVecEnv env(o);
  std::vector<float> obs;
  env.Reset(1, &obs);
  envs::StepResult r;
  const std::vector<float> a = {0.07f, 0.07f};
  for (int t = 1; t <= 3; ++t) {
    env.Step(a, &r);
    EXPECT_EQ(r.truncated[0], t == 3 ? 1 : 0);
    EXPECT_EQ(r.terminated[0], 0);
    EXPECT_LE(r.reward[0], 0.0f);
    EXPECT_GE(r.reward[0], -1.0f);
  }
  EXPECT_NE(r.final_obs[0], r.obs[0]);  // next episode already started
  EXPECT_EQ(r.info[0].episode_step, 3);
}

TEST(ToyTrackingVecEnv, RewardIsZeroAtTarget) {
  ToyEnvOptions o;
  o.num_envs = 1;
  ToyTrackingVecEnv env(o);
  std::vector<float> obs;
  env.Reset(3, &obs);
  envs::StepResult r;
  env.Step({static_cast<float>(env.Target(obs.data()))}, &r);
  EXPECT_NEAR(r.reward[0], 0.0f, 1e-10);
}

TEST(ToyTrackingVecEnv, SaveLoadReproducesTheFuture) {
  ToyEnvOptions o;
  o.num_envs = 2;
  o.terminate_prob = 0.2;
  ToyTrackingVecEnv env(o);
  std::vector<float> obs;
  env.Reset(5, &obs);
  envs::StepResult r1, r2;
  const std::vector<float> a = {0.05f, 0.1f};
  for (int t = 0; t < 7; ++t) env.Step(a, &r1);
  const std::string state = env.SaveState();
  std::vector<envs::StepResult> first(10);
  for (auto& s : first) env.Step(a, &s);
  ToyTrackingVecEnv other(o);
  other.Reset(999, &obs);
  other.LoadState(state);
  for (const auto& s : first) {
    other.Step(a, &r2);
    EXPECT_EQ(r2.obs, s.obs);
    EXPECT_EQ(r2.reward, s.reward);
    EXPECT_EQ(r2.terminated, s.terminated);
    EXPECT_EQ(r2.truncated, s.truncated);
  }
  EXPECT_THROW(other.LoadState("short"), std::invalid_argument);
}

}  // namespace
}  // namespace vsl::agents
