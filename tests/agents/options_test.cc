// Options: defaults, config parsing, Validate() error paths naming the key, lr schedule.
#include "agents/options.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "src/io/config.h"
#include "src/util/input_error.h"
#include "tests/util/error_of.h"

namespace vsl::agents {
namespace {

using ::vsl::test::ErrorOf;

TEST(Options, DefaultsAreValid) {
  EXPECT_NO_THROW(PolicyOptions().Validate());
  EXPECT_NO_THROW(TrainOptions().Validate());
  EXPECT_NO_THROW(OutputOptions().Validate());
}

TEST(Options, ParsesConfigAndRecordsKeys) {
  const auto cfg = io::Config::FromString(R"(
[train]
algorithm = "a2c"
num_envs = 4
n_steps = 1
gae_lambda = 0.0
learning_rate = 1e-3
lr_schedule = "cosine"
seed = 7
dist_rendezvous_timeout_s = 30.0
[agent]
hidden_sizes = [32, 16]
activation = "relu"
shared_trunk = true
[output]
run_dir = "checkpoints/x"
)",
                                          "t.toml");
  const TrainOptions t = TrainOptions::FromConfig(cfg.root());
  const PolicyOptions p = PolicyOptions::FromConfig(cfg.root());
  const OutputOptions o = OutputOptions::FromConfig(cfg.root());
  EXPECT_EQ(t.algorithm, "a2c");
  EXPECT_EQ(t.num_envs, 4);
  EXPECT_EQ(t.n_steps, 1);
  EXPECT_EQ(t.seed, 7u);
  EXPECT_EQ(t.lr_schedule, "cosine");
  EXPECT_EQ(p.hidden_sizes, (std::vector<int>{32, 16}));
  EXPECT_EQ(p.activation, "relu");
  EXPECT_TRUE(p.shared_trunk);
  EXPECT_EQ(o.run_dir, "checkpoints/x");
  EXPECT_EQ(t.rendezvous_timeout_s(), 30.0);
  EXPECT_EQ(t.dist_timeout_s, 300.0);
  EXPECT_EQ(TrainOptions().rendezvous_timeout_s(), 300.0);  // 0: as the collectives
  EXPECT_NO_THROW(cfg.CheckAllKeysUsed());
}

TEST(Options, ConfigErrorsNameFileLineAndKey) {
  const auto cfg = io::Config::FromString("[train]\ngamma = 1.5\n", "t.toml");
  const std::string e = ErrorOf([&] { TrainOptions::FromConfig(cfg.root()); });
  EXPECT_NE(e.find("t.toml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("train.gamma"), std::string::npos) << e;

  const auto cfg2 = io::Config::FromString("[agent]\nactivation = \"gelu\"\n", "a.toml");
  const std::string e2 = ErrorOf([&] { PolicyOptions::FromConfig(cfg2.root()); });
  EXPECT_NE(e2.find("agent.activation"), std::string::npos) << e2;
  EXPECT_NE(e2.find("gelu"), std::string::npos) << e2;

  const auto cfg3 = io::Config::FromString("[agent]\nhidden_sizes = [64, 2.5]\n", "a.toml");
  EXPECT_NE(ErrorOf([&] { PolicyOptions::FromConfig(cfg3.root()); }).find("agent.hidden_sizes"),
            std::string::npos);

  const auto cfg4 = io::Config::FromString("[train]\nnum_envs = 0\n", "a.toml");
  EXPECT_NE(ErrorOf([&] { TrainOptions::FromConfig(cfg4.root()); }).find("train.num_envs"),
            std::string::npos);
}

// The key lists of [agent], [train] and [output] (options.cc): types, bounds read with the
// key's location, the seed's sign and unknown keys, in the wording of the hand-written
// parser they replaced.
TEST(Options, ErrorMessagesOfEveryTable) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[agent]\nhidden_sizes = [32, 1.5]\n",
       "o.toml:2: key 'agent.hidden_sizes': layer width 1.5 is not an integer in [1, 65536]"},
      {"[agent]\nhidden_sizes = 3\n",
       "o.toml:2: key 'agent.hidden_sizes': expected an array of numbers, got integer"},
      {"[agent]\nactivation = \"gelu\"\n",
       "o.toml:2: key 'agent.activation': 'gelu' is not one of \"tanh\", \"relu\""},
      {"[agent]\nshared_trunk = 1\n",
       "o.toml:2: key 'agent.shared_trunk': expected true or false, got integer"},
      {"[agent]\nobs_clip = 0.0\n", "o.toml:2: key 'agent.obs_clip': value 0 must be > 0"},
      {"[agent]\nwidth = 3\n", "o.toml:2: key 'agent.width': unknown key"},
      {"[train]\nalgorithm = \"sac\"\n",
       "o.toml:2: key 'train.algorithm': 'sac' is not one of \"ppo\", \"a2c\""},
      {"[train]\ntotal_steps = \"many\"\n",
       "o.toml:2: key 'train.total_steps': expected an integer, got string"},
      {"[train]\nnum_envs = 0\n",
       "o.toml:2: key 'train.num_envs': value 0 out of range [1, 65536]"},
      {"[train]\nn_steps = 2000000\n",
       "o.toml:2: key 'train.n_steps': value 2000000 out of range [1, 1000000]"},
      {"[train]\ngamma = 1.5\n", "o.toml:2: key 'train.gamma': value 1.5 out of range [0, 1]"},
      {"[train]\nwarmup_updates = -1\n",
       "o.toml:2: key 'train.warmup_updates': value -1 out of range [0, 2147483647]"},
      {"[train]\nseed = -2\n", "o.toml:2: key 'train.seed': value -2 must be >= 0"},
      {"[train]\nthreads = 2000\n",
       "o.toml:2: key 'train.threads': value 2000 out of range [1, 1024]"},
      {"[train]\neval_max_steps = 0\n",
       "o.toml:2: key 'train.eval_max_steps': value 0 must be >= 1"},
      {"[train]\nnormalize_advantages = \"yes\"\n",
       "o.toml:2: key 'train.normalize_advantages': expected true or false, got string"},
      {"[train]\ndist_rendezvous_timeout_s = 0.05\n",
       "o.toml:2: key 'train.dist_rendezvous_timeout_s': value 0.05 must be 0 (as dist_timeout_s) "
       "or in [0.1, 86400]"},
      {"[train]\nlog_std_schedule = \"cosine\"\n",
       "o.toml:2: key 'train.log_std_schedule': 'cosine' is not one of \"learned\", \"linear\""},
      {"[train]\nlog_std_final = 3.0\n",
       "o.toml:2: key 'train.log_std_final': value 3 out of range [-20, 2]"},
      {"[train]\nlr = 0.1\n", "o.toml:2: key 'train.lr': unknown key"},
      {"[output]\nrun_dir = \"\"\n", "o.toml:2: key 'output.run_dir': must not be empty"},
      {"[output]\nrun_dir = 3\n", "o.toml:2: key 'output.run_dir': expected a string, got integer"},
  };
  for (const auto& [text, want] : cases) {
    const std::string got = ErrorOf([&] {
      const io::Config c = io::Config::FromString(text, "o.toml");
      PolicyOptions::FromConfig(c.root());
      TrainOptions::FromConfig(c.root());
      OutputOptions::FromConfig(c.root());
      c.CheckAllKeysUsed();
    });
    EXPECT_EQ(got, want) << text;
  }
}

TEST(Options, ValidateNamesTheKey) {
  struct Case {
    std::function<void(TrainOptions&)> set;
    const char* key;
  };
  const Case cases[] = {
      {[](TrainOptions& o) { o.algorithm = "sac"; }, "train.algorithm"},
      {[](TrainOptions& o) { o.learner = "eigen"; }, "train.learner"},
      {[](TrainOptions& o) { o.total_steps = 0; }, "train.total_steps"},
      {[](TrainOptions& o) { o.gamma = -0.1; }, "train.gamma"},
      {[](TrainOptions& o) { o.gae_lambda = 2; }, "train.gae_lambda"},
      {[](TrainOptions& o) { o.learning_rate = 0; }, "train.learning_rate"},
      {[](TrainOptions& o) { o.lr_schedule = "step"; }, "train.lr_schedule"},
      {[](TrainOptions& o) { o.ent_coef = -1; }, "train.ent_coef"},
      {[](TrainOptions& o) { o.max_grad_norm = -1; }, "train.max_grad_norm"},
      {[](TrainOptions& o) { o.minibatches = 3; }, "train.minibatches"},  // 512 % 3 != 0
      {[](TrainOptions& o) { o.clip_range = 0; }, "train.clip_range"},
      {[](TrainOptions& o) { o.threads = 0; }, "train.threads"},
      {[](TrainOptions& o) { o.keep_checkpoints = 0; }, "train.keep_checkpoints"},
      {[](TrainOptions& o) { o.eval_episodes = 0; }, "train.eval_episodes"},
      {[](TrainOptions& o) { o.dist_timeout_s = 0; }, "train.dist_timeout_s"},
      {[](TrainOptions& o) { o.dist_rendezvous_timeout_s = -1; },
       "train.dist_rendezvous_timeout_s"},
      {[](TrainOptions& o) { o.dist_rendezvous_timeout_s = 0.01; },
       "train.dist_rendezvous_timeout_s"},
  };
  for (const Case& c : cases) {
    TrainOptions o;
    c.set(o);
    const std::string e = ErrorOf([&] { o.Validate(); });
    EXPECT_NE(e.find(c.key), std::string::npos) << c.key << ": '" << e << "'";
  }
  PolicyOptions p;
  p.obs_clip = 0;
  EXPECT_NE(ErrorOf([&] { p.Validate(); }).find("agent.obs_clip"), std::string::npos);
  p = PolicyOptions();
  p.hidden_sizes = {0};
  EXPECT_NE(ErrorOf([&] { p.Validate(); }).find("agent.hidden_sizes"), std::string::npos);
  OutputOptions out;
  out.run_dir = "";
  EXPECT_NE(ErrorOf([&] { out.Validate(); }).find("output.run_dir"), std::string::npos);
}

TEST(Options, MinibatchesNeedNotDivideForA2c) {
  TrainOptions o;
  o.algorithm = "a2c";
  o.minibatches = 3;
  EXPECT_NO_THROW(o.Validate());
}

TEST(LogStdSchedule, LinearFromInitAtTheFirstUpdateToFinalAtTheLast) {
  TrainOptions o;
  o.num_envs = 1;
  o.n_steps = 1;
  o.minibatches = 1;
  o.total_steps = 5;  // 5 updates: p = 0, 1/4, ..., 1
  o.log_std_schedule = "linear";
  o.log_std_final = -2.5;
  EXPECT_DOUBLE_EQ(LogStdAt(o, -0.5, 0), -0.5);
  EXPECT_DOUBLE_EQ(LogStdAt(o, -0.5, 1), -1.0);
  EXPECT_DOUBLE_EQ(LogStdAt(o, -0.5, 4), -2.5);
  EXPECT_DOUBLE_EQ(LogStdAt(o, -0.5, 9), -2.5);  // past the run (a longer resume): held
  o.total_steps = 1;                             // one update: the initial value
  EXPECT_DOUBLE_EQ(LogStdAt(o, -0.5, 0), -0.5);
}

TEST(LearningRate, WarmupThenLinearOrCosineDecay) {
  TrainOptions o;
  o.num_envs = 1;
  o.n_steps = 1;
  o.total_steps = 11;  // 11 updates
  o.learning_rate = 1.0;
  o.warmup_updates = 2;
  o.lr_final_fraction = 0.1;
  o.lr_schedule = "linear";
  EXPECT_DOUBLE_EQ(LearningRateAt(o, 0), 0.5);
  EXPECT_DOUBLE_EQ(LearningRateAt(o, 1), 1.0);
  EXPECT_DOUBLE_EQ(LearningRateAt(o, 2), 1.0);     // first of 9 decay updates
  EXPECT_NEAR(LearningRateAt(o, 5), 0.7, 1e-12);   // p = 3/9: 1 - 0.9 / 3
  EXPECT_NEAR(LearningRateAt(o, 10), 0.2, 1e-12);  // last update, p = 8/9: not yet 0.1
  o.lr_schedule = "cosine";
  EXPECT_DOUBLE_EQ(LearningRateAt(o, 2), 1.0);
  EXPECT_NEAR(LearningRateAt(o, 5), 0.1 + 0.45 * 1.5, 1e-12);  // cos(pi / 3) = 0.5
  EXPECT_NEAR(LearningRateAt(o, 10), 0.1 + 0.45 * (1 + std::cos(8 * 3.14159265358979 / 9)), 1e-9);
  EXPECT_GT(LearningRateAt(o, 10), 0.1);
  o.lr_schedule = "constant";
  EXPECT_DOUBLE_EQ(LearningRateAt(o, 10), 1.0);
  EXPECT_EQ(o.total_updates(), 11);
}

}  // namespace
}  // namespace vsl::agents
