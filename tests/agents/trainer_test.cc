// Training loop: run directory contents, exact resume after SIGINT (bit for bit), NaN stop,
// refusal to overwrite a run, config parsing.
#include "agents/trainer.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "agents/checkpoint.h"
#include "agents/policy.h"
#include "agents/toy_env.h"
#include "src/io/config.h"
#include "src/model/input_error.h"

namespace vsl::agents {
namespace {
namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("vsl_trainer_test_" + name);
  fs::remove_all(p);
  return p.string();
}

VecEnvFactory ToyFactory(ToyEnvOptions eo) {
  return [eo](int n, uint64_t, int) {
    ToyEnvOptions e = eo;
    e.num_envs = n;
    return std::make_unique<ToyTrackingVecEnv>(e);
  };
}

TrainSetup SmallSetup(const std::string& algorithm, const std::string& dir) {
  TrainSetup s;
  s.train.algorithm = algorithm;
  s.train.num_envs = 4;
  s.train.n_steps = 8;
  s.train.minibatches = 2;
  s.train.ppo_epochs = 3;
  s.train.total_steps = 4 * 8 * 8;  // 8 updates
  s.train.warmup_updates = 2;
  s.train.lr_schedule = "cosine";
  s.train.ent_coef = 0.01;
  s.train.checkpoint_every_updates = 2;
  s.train.keep_checkpoints = 2;
  s.train.eval_every_updates = 3;
  s.train.eval_episodes = 2;
  s.train.seed = 42;
  s.agent.hidden_sizes = {16, 16};
  s.output.run_dir = dir;
  s.config_text = "[train]\nalgorithm = \"" + algorithm + "\"\n";
  s.progress = false;
  return s;
}

ToyEnvOptions SmallEnv() {
  ToyEnvOptions eo;
  eo.max_episode_steps = 5;
  eo.terminate_prob = 0.1;
  return eo;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// metrics.csv without the timing columns (steps_per_s, wall_s: the last two).
std::string MetricsWithoutTiming(const std::string& path) {
  std::istringstream in(ReadFile(path));
  std::string line, out;
  while (std::getline(in, line)) {
    for (int k = 0; k < 2; ++k) line = line.substr(0, line.rfind(','));
    out += line + "\n";
  }
  return out;
}

void ExpectSameModules(const torch::nn::Module& a, const torch::nn::Module& b) {
  const auto pa = a.named_parameters(), pb = b.named_parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (const auto& kv : pa) EXPECT_TRUE(torch::equal(kv.value(), pb[kv.key()])) << kv.key();
  const auto ba = a.named_buffers(), bb = b.named_buffers();
  ASSERT_EQ(ba.size(), bb.size());
  for (const auto& kv : ba) EXPECT_TRUE(torch::equal(kv.value(), bb[kv.key()])) << kv.key();
}

TEST(Trainer, WritesRunDirectory) {
  const std::string dir = TempDir("rundir");
  TrainSetup s = SmallSetup("ppo", dir);
  Trainer t(s, ToyFactory(SmallEnv()));
  const TrainOutcome out = t.Run(false);
  ASSERT_EQ(out.status, TrainStatus::kCompleted) << out.message;
  EXPECT_EQ(out.exit_code(), 0);
  EXPECT_EQ(out.updates, 8);
  EXPECT_EQ(out.steps, 256);
  EXPECT_EQ(ReadFile(dir + "/config.toml"), s.config_text);
  // keep_checkpoints = 2: ckpt_6 and ckpt_8 remain; best.pt from the evaluations.
  EXPECT_FALSE(fs::exists(dir + "/ckpt_2.pt"));
  EXPECT_FALSE(fs::exists(dir + "/ckpt_4.pt"));
  EXPECT_TRUE(fs::exists(dir + "/ckpt_6.pt"));
  EXPECT_TRUE(fs::exists(dir + "/ckpt_8.pt"));
  EXPECT_TRUE(fs::exists(dir + "/best.pt"));
  EXPECT_EQ(Trainer::LatestCheckpoint(dir), dir + "/ckpt_8.pt");
  std::istringstream metrics(ReadFile(dir + "/metrics.csv"));
  std::string line;
  int rows = -1;
  while (std::getline(metrics, line)) ++rows;
  EXPECT_EQ(rows, 8);
  std::istringstream eval(ReadFile(dir + "/eval.csv"));
  rows = -1;
  while (std::getline(eval, line)) ++rows;
  EXPECT_EQ(rows, 3);  // updates 3, 6 and the final 8
  CheckpointReader r(dir + "/ckpt_8.pt");
  EXPECT_EQ(r.state().update, 8);
  EXPECT_EQ(r.state().steps, 256);
  EXPECT_EQ(r.state().config_text, s.config_text);
  EXPECT_GT(r.state().episodes, 0);
  CheckpointReader best(dir + "/best.pt");
  EXPECT_EQ(best.state().update, best.state().best_update);
  // A second new run into the same directory is refused.
  Trainer again(s, ToyFactory(SmallEnv()));
  EXPECT_THROW(again.Run(false), InputError);
  fs::remove_all(dir);
}

// Interrupted by SIGINT after update 3, resumed in a new Trainer: the same final weights,
// optimizer-driven trajectory, metrics and evaluations as a straight run, bit for bit.
TEST(Trainer, SigintThenResumeMatchesStraightRunBitForBit) {
  for (const std::string algo : {"ppo", "a2c"}) {
    SCOPED_TRACE(algo);
    const std::string straight = TempDir("straight_" + algo);
    const std::string split = TempDir("split_" + algo);
    {
      Trainer t(SmallSetup(algo, straight), ToyFactory(SmallEnv()));
      ASSERT_EQ(t.Run(false).status, TrainStatus::kCompleted);
    }
    ClearStopRequest();
    InstallStopSignalHandlers();
    {
      Trainer t(SmallSetup(algo, split), ToyFactory(SmallEnv()));
      t.set_update_callback([](int64_t update) {
        if (update == 3) std::raise(SIGINT);
      });
      const TrainOutcome out = t.Run(false);
      ASSERT_EQ(out.status, TrainStatus::kInterrupted) << out.message;
      EXPECT_EQ(out.exit_code(), 0);
      EXPECT_EQ(out.updates, 3);
      EXPECT_EQ(out.last_checkpoint, split + "/ckpt_3.pt");
    }
    ClearStopRequest();
    std::signal(SIGINT, SIG_DFL);
    {
      Trainer t(SmallSetup(algo, split), ToyFactory(SmallEnv()));
      const TrainOutcome out = t.Run(true);
      ASSERT_EQ(out.status, TrainStatus::kCompleted) << out.message;
      EXPECT_EQ(out.updates, 8);
    }
    CheckpointReader a(straight + "/ckpt_8.pt"), b(split + "/ckpt_8.pt");
    ActorCritic pa = a.MakePolicy(), pb = b.MakePolicy();
    ExpectSameModules(*pa, *pb);
    EXPECT_EQ(a.state().steps, b.state().steps);
    EXPECT_EQ(a.state().episodes, b.state().episodes);
    EXPECT_EQ(a.state().obs, b.state().obs);
    EXPECT_EQ(a.state().env_state, b.state().env_state);
    EXPECT_EQ(a.state().recent_returns, b.state().recent_returns);
    EXPECT_TRUE(torch::equal(a.state().sample_rng_state, b.state().sample_rng_state));
    EXPECT_EQ(a.state().best_update, b.state().best_update);
    EXPECT_EQ(MetricsWithoutTiming(straight + "/metrics.csv"),
              MetricsWithoutTiming(split + "/metrics.csv"));
    EXPECT_EQ(ReadFile(straight + "/eval.csv"), ReadFile(split + "/eval.csv"));
    EXPECT_EQ(ReadFile(straight + "/best.pt").size() > 0, true);
    fs::remove_all(straight);
    fs::remove_all(split);
  }
}

// Resuming drops metrics rows written after the checkpoint (a crash between the two).
TEST(Trainer, ResumeDropsRowsAfterTheCheckpoint) {
  const std::string dir = TempDir("crash");
  TrainSetup s = SmallSetup("ppo", dir);
  s.train.total_steps = 4 * 8 * 4;  // 4 updates
  s.train.keep_checkpoints = 10;
  {
    Trainer t(s, ToyFactory(SmallEnv()));
    ASSERT_EQ(t.Run(false).status, TrainStatus::kCompleted);
  }
  fs::remove(dir + "/ckpt_4.pt");  // as if the process died before the final checkpoint
  {
    std::ofstream m(dir + "/metrics.csv", std::ios::app);
    m << "5,partial";  // and mid-row
  }
  Trainer t(s, ToyFactory(SmallEnv()));
  const TrainOutcome out = t.Run(true);
  ASSERT_EQ(out.status, TrainStatus::kCompleted) << out.message;
  std::istringstream metrics(ReadFile(dir + "/metrics.csv"));
  std::string line;
  std::vector<std::string> first;
  while (std::getline(metrics, line)) first.push_back(line.substr(0, line.find(',')));
  EXPECT_EQ(first, (std::vector<std::string>{"update", "1", "2", "3", "4"}));
  fs::remove_all(dir);
}

TEST(Trainer, NanRewardStopsWithoutWritingABadCheckpoint) {
  const std::string dir = TempDir("nan");
  TrainSetup s = SmallSetup("ppo", dir);
  s.train.keep_checkpoints = 10;
  s.train.eval_every_updates = 0;
  ToyEnvOptions eo = SmallEnv();
  eo.nan_reward_after_steps = 8 * 4 + 3;  // inside the 5th update's rollout
  Trainer t(s, ToyFactory(eo));
  const TrainOutcome out = t.Run(false);
  EXPECT_EQ(out.status, TrainStatus::kDiverged);
  EXPECT_EQ(out.exit_code(), 1);
  EXPECT_EQ(out.updates, 5);
  EXPECT_NE(out.message.find("diverged"), std::string::npos) << out.message;
  EXPECT_EQ(out.last_checkpoint, dir + "/ckpt_4.pt");
  EXPECT_FALSE(fs::exists(dir + "/ckpt_5.pt"));
  EXPECT_FALSE(fs::exists(dir + "/ckpt_6.pt"));
  CheckpointReader r(dir + "/ckpt_4.pt");
  ActorCritic p = r.MakePolicy();
  EXPECT_TRUE(AllFinite(*p));
  fs::remove_all(dir);
}

TEST(Trainer, ResumeWithoutCheckpointIsAnInputError) {
  const std::string dir = TempDir("empty");
  fs::create_directories(dir);
  Trainer t(SmallSetup("ppo", dir), ToyFactory(SmallEnv()));
  EXPECT_THROW(t.Run(true), InputError);
  fs::remove_all(dir);
}

TEST(Trainer, SetupFromConfig) {
  const auto cfg = io::Config::FromString(
      "[train]\nnum_envs = 2\nn_steps = 4\nminibatches = 2\n[agent]\nobs_clip = 5.0\n"
      "[output]\nrun_dir = \"checkpoints/t\"\n",
      "t.toml");
  const TrainSetup s = TrainSetupFromConfig(cfg.root(), cfg.ToToml());
  EXPECT_EQ(s.train.num_envs, 2);
  EXPECT_EQ(s.agent.obs_clip, 5.0);
  EXPECT_EQ(s.output.run_dir, "checkpoints/t");
  EXPECT_NO_THROW(cfg.CheckAllKeysUsed());
  const auto bad = io::Config::FromString("[train]\nnum_env = 2\n", "t.toml");
  TrainSetupFromConfig(bad.root(), "");
  EXPECT_THROW(bad.CheckAllKeysUsed(), InputError);  // the misspelt key is rejected
}

TEST(Trainer, EnvOfWrongSizeIsRejected) {
  TrainSetup s = SmallSetup("ppo", TempDir("wrong"));
  EXPECT_THROW(Trainer(s,
                       [](int, uint64_t, int) {
                         ToyEnvOptions e;
                         e.num_envs = 3;
                         return std::make_unique<ToyTrackingVecEnv>(e);
                       }),
               std::runtime_error);
}

}  // namespace
}  // namespace vsl::agents
