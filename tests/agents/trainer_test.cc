// Training loop: run directory contents, exact resume after SIGINT (bit for bit), NaN stop,
// refusal to overwrite a run, config parsing. Distributed (ranks as processes of the toy
// worker on loopback, each wait bounded): bit-identical parameters on every rank, 2 ranks x E
// envs against 1 rank x 2E, a killed or hung rank named within the timeout, exact resume of
// a 2-rank run, and resume with another world size refused.
#include "agents/trainer.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "agents/checkpoint.h"
#include "agents/policy.h"
#include "agents/run_dir.h"
#include "agents/toy_env.h"
#include "src/io/config.h"
#include "src/util/input_error.h"
#include "tests/agents/dist_test_util.h"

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

// The worker's toy run (dist_test_util.h) in this process: 4 envs, 8 updates.
TrainSetup SmallSetup(const std::string& algorithm, const std::string& dir) {
  TrainSetup s = testing::ToyWorkerSetup(dir, algorithm, 4, 8, 1, 30.0);
  s.train.keep_checkpoints = 2;
  s.train.eval_episodes = 2;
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
  EXPECT_EQ(LatestCheckpoint(dir), dir + "/ckpt_8.pt");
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

// train.log_std_schedule = "linear": the log std is the schedule's at every update (the
// entropy in metrics.csv is the pre-squash Gaussian's of it) on both learners, and the
// final checkpoint holds the last update's value exactly (the loss does not move it);
// "learned" moves it.
TEST(Trainer, LinearLogStdScheduleFixesTheLogStdOnBothLearners) {
  for (const std::string learner : {"flat", "libtorch"}) {
    for (const std::string schedule : {"linear", "learned"}) {
      const std::string dir = TempDir("logstd_" + learner + "_" + schedule);
      TrainSetup s = SmallSetup("ppo", dir);
      s.train.learner = learner;
      s.train.log_std_schedule = schedule;
      s.train.log_std_final = -2.0;
      Trainer t(s, ToyFactory(SmallEnv()));
      ASSERT_EQ(t.Run(false).status, TrainStatus::kCompleted) << learner;
      CheckpointReader r(dir + "/ckpt_8.pt");
      const float got = r.MakePolicy()->log_std().item<float>();
      const float last = static_cast<float>(LogStdAt(s.train, s.agent.log_std_init, 7));
      if (schedule == "learned") {
        EXPECT_NE(got, static_cast<float>(s.agent.log_std_init)) << learner;
        EXPECT_NE(got, last) << learner;
        fs::remove_all(dir);
        continue;
      }
      EXPECT_EQ(got, last) << learner;
      std::istringstream metrics(ReadFile(dir + "/metrics.csv"));
      std::string line;
      std::getline(metrics, line);  // header: entropy is the 8th column
      for (int64_t u = 0; std::getline(metrics, line); ++u) {
        std::istringstream row(line);
        std::string cell;
        for (int k = 0; k < 8; ++k) std::getline(row, cell, ',');
        const double log_std = static_cast<float>(LogStdAt(s.train, s.agent.log_std_init, u));
        EXPECT_NEAR(std::stod(cell), 0.5 + 0.5 * std::log(2.0 * M_PI) + log_std, 1e-6)
            << learner << " update " << u;
      }
      fs::remove_all(dir);
    }
  }
}

TEST(Trainer, ProfileAccountsForTheRunsWallTime) {
  // TrainProfile (trainer.h): every part >= 0, the parts and `other` add up to wall_s, and
  // the parts the toy run exercises (rollouts, updates, evaluations, checkpoints) took time.
  const std::string dir = TempDir("profile");
  Trainer t(SmallSetup("ppo", dir), ToyFactory(SmallEnv()));
  const TrainOutcome out = t.Run(false);
  ASSERT_EQ(out.status, TrainStatus::kCompleted) << out.message;
  const TrainProfile& p = out.profile;
  EXPECT_EQ(p.updates, 8);
  EXPECT_DOUBLE_EQ(p.wall_s, out.wall_s);
  const double parts[] = {
      p.rollout_env_s,    p.rollout_policy_s,  p.rollout_buffer_s,   p.gae_s,
      p.update_forward_s, p.update_backward_s, p.update_optimizer_s, p.evaluate_s,
      p.checkpoint_s};
  double sum = p.other_s;
  for (double x : parts) {
    EXPECT_GE(x, 0.0);
    sum += x;
  }
  EXPECT_NEAR(sum, p.wall_s, 1e-9 * std::max(1.0, p.wall_s));
  EXPECT_GE(p.other_s, -1e-9);
  EXPECT_GT(p.rollout_env_s + p.rollout_policy_s, 0.0);
  EXPECT_GT(p.update_backward_s, 0.0);
  EXPECT_GT(p.update_optimizer_s, 0.0);
  const std::string f = p.Format();
  EXPECT_NE(f.find("profile_updates=8\n"), std::string::npos) << f;
  EXPECT_NE(f.find("profile_update_backward_s="), std::string::npos) << f;
  EXPECT_NE(f.find("# update_optimizer "), std::string::npos) << f;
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
    EXPECT_EQ(a.state().env_states, b.state().env_states);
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

// ---------------------------------------------------------------------------------------
// Distributed runs: the worker's toy run (dist_test_util.h) on 2 ranks, as torchrun would
// start them. Every wait has a deadline after which the ranks are killed and the test fails.
constexpr double kDeadlineS = 120.0;

std::vector<std::string> WorkerArgs(const std::string& run, const std::string& algo, int envs,
                                    int updates, std::vector<std::string> extra = {},
                                    const std::string& timeout_s = "30") {
  std::vector<std::string> a{"--dir",     run,
                             "--algo",    algo,
                             "--envs",    std::to_string(envs),
                             "--updates", std::to_string(updates),
                             "--timeout", timeout_s};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

// Starts `world` ranks, waits for all (deadline), expects each to exit with `code`.
std::vector<testing::Proc> RunRanks(int world, const std::vector<std::string>& args,
                                    const std::string& log, int code = 0) {
  auto p = testing::SpawnRanks(world, args, log);
  EXPECT_TRUE(testing::WaitAll(&p, kDeadlineS)) << "ranks killed at the deadline";
  for (size_t r = 0; r < p.size(); ++r)
    EXPECT_EQ(p[r].code(), code) << "rank " << r << ":\n" << p[r].output();
  return p;
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

TEST(TrainerDistributed, TwoRanksKeepBitIdenticalParametersAfterEveryUpdate) {
  for (const std::string algo : {"ppo", "a2c"}) {
    SCOPED_TRACE(algo);
    const std::string dir = TempDir("dist_identical_" + algo);
    fs::create_directories(dir);
    RunRanks(2, WorkerArgs(dir + "/run", algo, 2, 6, {"--digest-log", dir + "/digest"}),
             dir + "/log");
    const auto d0 = Lines(ReadFile(dir + "/digest.0")), d1 = Lines(ReadFile(dir + "/digest.1"));
    ASSERT_EQ(d0.size(), 6u);
    EXPECT_EQ(d0, d1);  // "update digest" of all parameters and buffers, after every update
    for (size_t k = 1; k < d0.size(); ++k) EXPECT_NE(d0[k].substr(2), d0[k - 1].substr(2));
    fs::remove_all(dir);
  }
}

// 2 ranks x 2 envs against 1 rank x 4 envs: the same G = 4 envs (seeds 42..45), the same
// action noise, minibatches and normalizer batches, so only the float summation order of the
// reductions differs (a gradient summed as two partial sums, GEMMs blocked over half the rows,
// advantage statistics in double instead of float). Float32 sums of n <= 256 terms carry a
// relative error rho <= n * 2^-24 = 1.5e-5. Adam's step lr * m / (sqrt(v) + eps) is
// homogeneous of degree 0 in the gradient history (|m| <= sqrt(v)), so a relative gradient
// error moves a step by at most lr * rho = 3e-4 * 1.5e-5 = 4.5e-9; over 6 updates x 3 epochs
// x 2 minibatches = 36 steps that is 1.6e-7, and the feedback through the next rollouts
// (actions, hence rewards, move continuously with the weights) is of the same order. Hence
// 1e-6 absolute on every weight (measured: 3e-8). The toy env's observations and episode ends
// do not depend on the actions, so step and episode counts and observations agree exactly and
// the normalizer (which sees only observations) to float64 rounding; returns, which depend on
// the actions, agree to 1e-5 relative.
TEST(TrainerDistributed, TwoRanksMatchOneRankWithTwiceTheEnvs) {
  const std::string dir = TempDir("dist_vs_single");
  fs::create_directories(dir);
  RunRanks(2, WorkerArgs(dir + "/two", "ppo", 2, 6), dir + "/two");
  RunRanks(1, WorkerArgs(dir + "/one", "ppo", 4, 6), dir + "/one");
  CheckpointReader a(dir + "/two/ckpt_6.pt"), b(dir + "/one/ckpt_6.pt");
  EXPECT_EQ(a.state().steps, 192);
  EXPECT_EQ(a.state().steps, b.state().steps);
  EXPECT_EQ(a.state().episodes, b.state().episodes);
  EXPECT_EQ(a.state().ep_length, b.state().ep_length);
  EXPECT_EQ(a.state().obs, b.state().obs);
  ASSERT_EQ(a.state().recent_returns.size(), b.state().recent_returns.size());
  for (size_t k = 0; k < a.state().recent_returns.size(); ++k)
    EXPECT_NEAR(a.state().recent_returns[k], b.state().recent_returns[k],
                1e-5 * std::abs(b.state().recent_returns[k]) + 1e-9);
  ActorCritic pa = a.MakePolicy(), pb = b.MakePolicy();
  double max_diff = 0.0;
  for (const auto& kv : pa->named_parameters()) {
    max_diff = std::max(max_diff,
                        (kv.value() - pb->named_parameters()[kv.key()]).abs().max().item<double>());
    EXPECT_TRUE(torch::allclose(kv.value(), pb->named_parameters()[kv.key()], 0.0, 1e-6))
        << kv.key();
  }
  for (const auto& kv : pa->named_buffers())  // the normalizer saw the same observations
    EXPECT_TRUE(torch::allclose(kv.value(), pb->named_buffers()[kv.key()], 1e-12, 0.0)) << kv.key();
  RecordProperty("max_abs_weight_difference", std::to_string(max_diff));
  std::printf("2 ranks x 2 envs vs 1 rank x 4 envs: max |weight difference| %.3g\n", max_diff);
  fs::remove_all(dir);
}

// A rank SIGKILLed after update 3: rank 0 fails with a message naming it, long before the
// 30 s timeout (the closed connection is seen at once), and every checkpoint left is whole.
TEST(TrainerDistributed, KilledRankFailsTheRunNamingItAndLeavesNoBrokenCheckpoint) {
  const std::string dir = TempDir("dist_kill");
  fs::create_directories(dir);
  auto p = testing::SpawnRanks(
      2, WorkerArgs(dir + "/run", "ppo", 2, 8, {"--kill-at", "3", "--fault-rank", "1"}),
      dir + "/log");
  ASSERT_TRUE(testing::WaitAll(&p, kDeadlineS));
  EXPECT_TRUE(p[1].killed_by(SIGKILL));
  const std::string out = p[0].output();
  EXPECT_EQ(p[0].code(), 1) << out;
  EXPECT_NE(out.find("rank 0/2: distributed training failed in collective"), std::string::npos)
      << out;
  EXPECT_NE(out.find("rank 1 stopped responding"), std::string::npos) << out;
  EXPECT_LT(p[0].seconds - p[1].seconds, 30.0);
  int ckpts = 0;
  for (const auto& e : fs::directory_iterator(dir + "/run")) {
    const std::string name = e.path().filename().string();
    EXPECT_EQ(name.find(".tmp"), std::string::npos) << name;
    if (name.rfind("ckpt_", 0) == 0) {
      CheckpointReader r(e.path().string());  // loads: whole
      EXPECT_LE(r.state().update, 3);
      ++ckpts;
    }
  }
  EXPECT_GE(ckpts, 1);
  fs::remove_all(dir);
}

// A rank that stops calling collectives (alive: its heartbeat goes on) is named once the 5 s
// timeout has passed (long enough that a loaded machine does not stall a live rank that
// long); the test then kills it, as the launcher would.
TEST(TrainerDistributed, HungRankIsNamedWithinTheTimeout) {
  const std::string dir = TempDir("dist_hang");
  fs::create_directories(dir);
  const auto args =
      WorkerArgs(dir + "/run", "ppo", 2, 8, {"--hang-at", "2", "--fault-rank", "1"}, "5");
  auto p = testing::SpawnRanks(2, args, dir + "/log");
  std::vector<testing::Proc> rank0{p[0]};
  ASSERT_TRUE(testing::WaitAll(&rank0, kDeadlineS)) << "rank 0 did not give up on rank 1";
  std::vector<testing::Proc> rank1{p[1]};
  testing::WaitAll(&rank1, 0.0);  // kills the hung rank
  const std::string out = rank0[0].output();
  EXPECT_EQ(rank0[0].code(), 1) << out;
  EXPECT_NE(out.find("rank 1 is alive but has not reached collective"), std::string::npos) << out;
  fs::remove_all(dir);
}

// A 2-rank run stopped at update 4 by a signal to rank 1 only (both stop there), resumed on
// 2 ranks, ends bit for bit where a straight 2-rank run ends.
TEST(TrainerDistributed, TwoRankRunResumesExactly) {
  const std::string dir = TempDir("dist_resume");
  fs::create_directories(dir);
  RunRanks(2, WorkerArgs(dir + "/straight", "ppo", 2, 8), dir + "/s");
  const auto first =
      RunRanks(2, WorkerArgs(dir + "/split", "ppo", 2, 8, {"--stop-at", "4", "--fault-rank", "1"}),
               dir + "/a");
  EXPECT_NE(first[0].output().find("stopped at update 4"), std::string::npos) << first[0].output();
  RunRanks(2, WorkerArgs(dir + "/split", "ppo", 2, 8, {"--resume"}), dir + "/b");
  CheckpointReader a(dir + "/straight/ckpt_8.pt"), b(dir + "/split/ckpt_8.pt");
  ActorCritic pa = a.MakePolicy(), pb = b.MakePolicy();
  ExpectSameModules(*pa, *pb);
  EXPECT_EQ(a.state().steps, b.state().steps);
  EXPECT_EQ(a.state().episodes, b.state().episodes);
  EXPECT_EQ(a.state().obs, b.state().obs);
  EXPECT_EQ(a.state().env_states, b.state().env_states);
  EXPECT_EQ(a.state().recent_returns, b.state().recent_returns);
  EXPECT_TRUE(torch::equal(a.state().sample_rng_state, b.state().sample_rng_state));
  EXPECT_EQ(MetricsWithoutTiming(dir + "/straight/metrics.csv"),
            MetricsWithoutTiming(dir + "/split/metrics.csv"));
  EXPECT_EQ(ReadFile(dir + "/straight/eval.csv"), ReadFile(dir + "/split/eval.csv"));

  // The same checkpoint on another world size is refused, naming the one it needs.
  const std::string resumed = dir + "/split";
  fs::remove(resumed + "/ckpt_8.pt");  // resume from ckpt_6 (an unfinished run)
  TrainSetup one = testing::ToyWorkerSetup(resumed, "ppo", 4, 8, 1, 30.0);
  Trainer t(one, testing::ToyWorkerFactory());
  try {
    t.Run(true);
    FAIL() << "a 2-rank checkpoint was resumed on 1 rank";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("written by a run of 2 ranks; resume it with 2"),
              std::string::npos)
        << e.what();
  }
  const auto three = RunRanks(3, WorkerArgs(resumed, "ppo", 2, 8, {"--resume"}), dir + "/c", 2);
  EXPECT_NE(three[1].output().find("resume it with 2"), std::string::npos) << three[1].output();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace vsl::agents
