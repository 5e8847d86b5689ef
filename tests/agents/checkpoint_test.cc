// Checkpoint round trip (weights, normalizer, Adam state, RNG states, counters) and errors;
// a run directory written by the serialiser before issue 28 (tests/agents/data/) still
// loads, re-serialises to the same bytes, and resumes to the same run as its straight twin.
#include "agents/checkpoint.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>
#include <torch/torch.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "agents/toy_env.h"
#include "agents/trainer.h"
#include "src/util/input_error.h"
#include "tests/agents/dist_test_util.h"

namespace vsl::agents {
namespace {
namespace fs = std::filesystem;

TEST(Checkpoint, RoundTripRestoresEverything) {
  const std::string path = (fs::temp_directory_path() / "vsl_ckpt_test.pt").string();
  torch::manual_seed(0);
  PolicyArch arch;
  arch.obs_dim = 3;
  arch.action_low = 0.02;
  arch.action_high = 0.12;
  arch.obs_positions_m = {-900, -600, -300};
  arch.options.hidden_sizes = {8};
  arch.options.activation = "relu";
  arch.options.shared_trunk = true;
  ActorCritic p(arch.obs_dim, arch.action_low, arch.action_high, arch.options);
  p->UpdateObsStats(torch::randn({10, 3}) * 7 + 3);
  torch::optim::Adam opt(p->parameters(), torch::optim::AdamOptions(1e-3));
  // Take two Adam steps so the moments are non-trivial.
  for (int k = 0; k < 2; ++k) {
    opt.zero_grad();
    p->Value(torch::randn({5, 3})).pow(2).mean().backward();
    opt.step();
  }
  at::Generator gen = at::detail::createCPUGenerator(9);
  TrainingState st;
  st.update = 12;
  st.steps = 3456;
  st.episodes = 78;
  st.wall_s = 1.5;
  st.obs = {1.f, 2.f, 3.f};
  st.ep_return = {0.25};
  st.ep_length = {4};
  st.recent_returns = {-1.0, -2.0};
  st.best_eval_return = -0.5;
  st.best_update = 9;
  st.env_states = {std::string("\0\1\2binary\xff", 10), std::string("rank 1")};
  st.sample_rng_state = gen.get_state();
  st.default_rng_state = at::detail::getDefaultCPUGenerator().get_state();
  st.config_text = "[train]\nseed = 1\n";
  WriteCheckpoint(path, arch, *p, &opt, st);
  EXPECT_FALSE(fs::exists(path + ".tmp"));

  CheckpointReader r(path);
  EXPECT_EQ(r.arch().obs_dim, 3);
  EXPECT_EQ(r.arch().obs_positions_m, arch.obs_positions_m);
  EXPECT_EQ(r.arch().options.hidden_sizes, arch.options.hidden_sizes);
  EXPECT_EQ(r.arch().options.activation, "relu");
  EXPECT_TRUE(r.arch().options.shared_trunk);
  EXPECT_EQ(r.state().update, 12);
  EXPECT_EQ(r.state().steps, 3456);
  EXPECT_EQ(r.state().episodes, 78);
  EXPECT_EQ(r.state().obs, st.obs);
  EXPECT_EQ(r.state().ep_return, st.ep_return);
  EXPECT_EQ(r.state().ep_length, st.ep_length);
  EXPECT_EQ(r.state().recent_returns, st.recent_returns);
  EXPECT_EQ(r.state().env_states, st.env_states);
  EXPECT_EQ(r.state().best_update, 9);
  EXPECT_EQ(r.state().config_text, st.config_text);
  ActorCritic q = r.MakePolicy();
  for (const auto& kv : p->named_parameters())
    EXPECT_TRUE(torch::equal(kv.value(), q->named_parameters()[kv.key()])) << kv.key();
  for (const auto& kv : p->named_buffers())
    EXPECT_TRUE(torch::equal(kv.value(), q->named_buffers()[kv.key()])) << kv.key();
  // The restored generator continues the same stream.
  at::Generator g2 = at::detail::createCPUGenerator(0);
  g2.set_state(r.state().sample_rng_state);
  EXPECT_TRUE(torch::equal(torch::randn({4}, gen), torch::randn({4}, g2)));
  // The restored Adam takes the same next step.
  torch::optim::Adam opt2(q->parameters(), torch::optim::AdamOptions(1e-3));
  r.LoadOptimizer(opt2);
  const torch::Tensor x = torch::randn({5, 3});
  for (auto* pair : {&opt, &opt2}) {
    ActorCritic& net = pair == &opt ? p : q;
    pair->zero_grad();
    net->Value(x).pow(2).mean().backward();
    pair->step();
  }
  for (const auto& kv : p->named_parameters())
    EXPECT_TRUE(torch::equal(kv.value(), q->named_parameters()[kv.key()])) << kv.key();
  fs::remove(path);
}

TEST(Checkpoint, MissingOrForeignFilesAreInputErrors) {
  EXPECT_THROW(CheckpointReader("/nonexistent/ckpt.pt"), InputError);
  const std::string path = (fs::temp_directory_path() / "vsl_ckpt_garbage.pt").string();
  {
    std::ofstream f(path);
    f << "not a checkpoint";
  }
  EXPECT_THROW(CheckpointReader{path}, InputError);
  // A valid torch archive that is not a vsl checkpoint.
  torch::serialize::OutputArchive a;
  a.write("x", torch::ones({1}));
  a.save_to(path);
  EXPECT_THROW(CheckpointReader{path}, InputError);
  fs::remove(path);
}

// Written by the serialiser of e8a7d84 (before the one entry list of agents/archive.h) with
// the trainer test's toy setup: policy_straight (8 updates), policy_split (stopped after
// update 3) and ckpt_3 of the split run re-serialised without its optimizer.
const std::string kOld = std::string(VSL_SOURCE_DIR) + "/tests/agents/data/";

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(Checkpoint, TodaysFormatReserializesToTheSameBytes) {
  CheckpointReader r(kOld + "policy_split/ckpt_3.pt");
  EXPECT_EQ(r.state().update, 3);
  ActorCritic p = r.MakePolicy();
  EXPECT_EQ(SerializeCheckpoint(r.arch(), *p, nullptr, r.state()),
            ReadBytes(kOld + "policy_ckpt_3_no_optimizer.pt"));
}

// The fixtures' run: the toy worker setup, 8 updates of 4 envs, PPO.
std::unique_ptr<Trainer> FixtureTrainer(const fs::path& dir) {
  TrainSetup s = testing::ToyWorkerSetup(dir.string(), "ppo", 4, 8, 1, 30.0);
  s.train.keep_checkpoints = 2;
  s.train.eval_episodes = 2;
  ToyEnvOptions eo;
  eo.max_episode_steps = 5;
  eo.terminate_prob = 0.1;
  return std::make_unique<Trainer>(s, [eo](int n, uint64_t, int) {
    ToyEnvOptions e = eo;
    e.num_envs = n;
    return std::make_unique<ToyTrackingVecEnv>(e);
  });
}

// The fixtures' generator (docs/testing.md "Fixtures"): with VSL_WRITE_FIXTURES=1 it rewrites
// tests/agents/data/policy_* from today's trainer and serialiser (needed when the training's
// bits change); otherwise it is skipped.
TEST(Checkpoint, WritesTheFixtures) {
  if (std::getenv("VSL_WRITE_FIXTURES") == nullptr) GTEST_SKIP() << "VSL_WRITE_FIXTURES unset";
  const fs::path tmp = fs::temp_directory_path() / ("vsl_ckpt_fix_" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  ASSERT_EQ(FixtureTrainer(tmp / "straight")->Run(false).status, TrainStatus::kCompleted);
  ClearStopRequest();
  {
    std::unique_ptr<Trainer> t = FixtureTrainer(tmp / "split");
    t->set_update_callback([](int64_t update) {
      if (update == 3) RequestStop();
    });
    ASSERT_EQ(t->Run(false).status, TrainStatus::kInterrupted);
    ClearStopRequest();
  }
  for (const char* d : {"policy_straight", "policy_split"}) fs::remove_all(kOld + d);
  fs::create_directories(kOld + "policy_straight");
  fs::create_directories(kOld + "policy_split");
  for (const char* f : {"ckpt_8.pt", "eval.csv"})
    fs::copy_file(tmp / "straight" / f, kOld + "policy_straight/" + f);
  for (const char* f : {"ckpt_3.pt", "config.toml", "eval.csv", "metrics.csv"})
    fs::copy_file(tmp / "split" / f, kOld + "policy_split/" + f);
  CheckpointReader r(kOld + "policy_split/ckpt_3.pt");
  ActorCritic p = r.MakePolicy();
  std::ofstream(kOld + "policy_ckpt_3_no_optimizer.pt", std::ios::binary)
      << SerializeCheckpoint(r.arch(), *p, nullptr, r.state());
  fs::remove_all(tmp);
}

TEST(Checkpoint, TodaysRunResumesToTheStraightRun) {
  const fs::path dir = fs::temp_directory_path() / ("vsl_ckpt_old_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::copy(kOld + "policy_split", dir, fs::copy_options::recursive);
  std::unique_ptr<Trainer> t = FixtureTrainer(dir);
  ASSERT_EQ(t->Run(true).status, TrainStatus::kCompleted);
  CheckpointReader a(kOld + "policy_straight/ckpt_8.pt"), b((dir / "ckpt_8.pt").string());
  ActorCritic pa = a.MakePolicy(), pb = b.MakePolicy();
  for (const auto& kv : pa->named_parameters())
    EXPECT_TRUE(torch::equal(kv.value(), pb->named_parameters()[kv.key()])) << kv.key();
  EXPECT_EQ(a.state().steps, b.state().steps);
  EXPECT_EQ(a.state().obs, b.state().obs);
  EXPECT_EQ(a.state().env_states, b.state().env_states);
  EXPECT_EQ(a.state().recent_returns, b.state().recent_returns);
  EXPECT_TRUE(torch::equal(a.state().sample_rng_state, b.state().sample_rng_state));
  EXPECT_EQ(ReadBytes(kOld + "policy_straight/eval.csv"), ReadBytes((dir / "eval.csv").string()));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace vsl::agents
