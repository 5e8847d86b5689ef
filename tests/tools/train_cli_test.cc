// End-to-end tests of distributed `vsl train` on the default corridor (tiny runs): the local
// launcher (--nproc 2), its refusals, resume on another world size, and the cluster recipes
// of the README: torchrun (Debian's, with the --redirects workaround) and Open MPI's mpirun,
// skipped where the launcher is not installed. Every command runs under `timeout`.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "tests/tools/cli_test_util.h"

namespace vsl {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::Quote;
using testing::RunShell;
using testing::RunVsl;

const std::string kDefault = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";

// 2 updates of 2 ranks x 2 envs x 8 steps (64 steps), an evaluation and a checkpoint each.
std::vector<std::string> TinyRun(const std::string& run_dir) {
  return {"--config",
          kDefault,
          "--quiet",
          "--set",
          "output.run_dir=\"" + run_dir + "\"",
          "--set",
          "train.num_envs=2",
          "--set",
          "train.n_steps=8",
          "--set",
          "train.minibatches=2",
          "--set",
          "train.total_steps=64",
          "--set",
          "train.eval_every_updates=1",
          "--set",
          "train.eval_episodes=1",
          "--set",
          "train.checkpoint_every_updates=1",
          "--set",
          "train.dist_timeout_s=60.0"};
}

std::string Command(const std::string& prefix, const std::vector<std::string>& args) {
  std::string cmd = prefix;
  for (const auto& a : args) cmd += " " + Quote(a);
  return cmd;
}

// Data rows of metrics.csv: update,steps,...
std::vector<std::string> MetricsRows(const std::string& run) {
  std::istringstream in(testing::Slurp(run + "/metrics.csv"));
  std::vector<std::string> rows;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) rows.push_back(line.substr(0, line.find(',', line.find(',') + 1)));
  return rows;
}

class TrainDistributedTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/vsl_train_cli_" + std::to_string(::getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string dir_;
};

TEST_F(TrainDistributedTest, NprocTwoTrainsWithGlobalStepsAndResumeNeedsTheSameWorldSize) {
  const std::string run = dir_ + "/run";
  std::vector<std::string> args{"train", "--nproc", "2"};
  for (const auto& a : TinyRun(run)) args.push_back(a);
  const auto r = RunShell(Command("timeout 300 " + Quote(VSL_BINARY), args));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("vsl train: rank 1/2 pid"));
  EXPECT_THAT(r.output, HasSubstr("training complete: 2 updates, 64 steps"));
  EXPECT_THAT(r.output, HasSubstr("2 ranks: all-reduce"));
  // Rank 0 alone wrote one row per update, with the steps of both ranks.
  EXPECT_EQ(MetricsRows(run), (std::vector<std::string>{"1,32", "2,64"}));
  for (const char* f : {"config.toml", "eval.csv", "best.pt", "ckpt_1.pt", "ckpt_2.pt"})
    EXPECT_TRUE(fs::exists(fs::path(run) / f)) << f;
  // One process cannot continue the 2-rank run exactly: refused, naming the world size.
  fs::remove(run + "/ckpt_2.pt");
  const auto one =
      RunShell(Command("timeout 300 " + Quote(VSL_BINARY), {"train", "--resume", run}));
  EXPECT_EQ(one.code, 2) << one.output;
  EXPECT_THAT(one.output, HasSubstr("written by a run of 2 ranks; resume it with 2"));
  // Two can.
  const auto two = RunShell(
      Command("timeout 300 " + Quote(VSL_BINARY), {"train", "--resume", run, "--nproc", "2"}));
  EXPECT_EQ(two.code, 0) << two.output;
  EXPECT_THAT(two.output, HasSubstr("training complete: 2 updates, 64 steps"));
}

TEST_F(TrainDistributedTest, NprocUnderALauncherIsRefused) {
  std::vector<std::string> args{"train", "--nproc", "2"};
  for (const auto& a : TinyRun(dir_ + "/run")) args.push_back(a);
  const auto r = RunShell(Command("RANK=0 WORLD_SIZE=1 timeout 60 " + Quote(VSL_BINARY), args));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--nproc starts the ranks itself"));
  const auto bad = RunShell(Command("RANK=0 WORLD_SIZE=2 timeout 60 " + Quote(VSL_BINARY),
                                    std::vector<std::string>{"train", "--config", kDefault}));
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_THAT(bad.output, HasSubstr("MASTER_ADDR is not set"));
}

// The README's torchrun recipe on one node (Debian's torchrun, Python 3.11: --redirects 2
// --tee 1 --log_dir work around its log redirection bug of torch < 2.0). The static
// rendezvous (--master_addr/--master_port): the agent hosts the store, the ranks connect under
// /worker/attempt_0.
TEST_F(TrainDistributedTest, TorchrunRecipe) {
  if (RunShell("/usr/bin/python3 -c 'import torch.distributed.run'").code != 0)
    GTEST_SKIP() << "python3-torch (torchrun) is not installed";
  std::vector<std::string> args{"train"};
  for (const auto& a : TinyRun(dir_ + "/run")) args.push_back(a);
  const auto r = RunShell(
      Command("timeout 300 /usr/bin/python3 -m torch.distributed.run --nnodes 1 --nproc_per_node 2 "
              "--master_addr 127.0.0.1 --master_port $((20000 + $$ % 20000)) --redirects 2 --tee 1 "
              "--log_dir " +
                  Quote(dir_ + "/logs") + " --no_python " + Quote(VSL_BINARY),
              args));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("training complete: 2 updates, 64 steps"));
  EXPECT_EQ(MetricsRows(dir_ + "/run"), (std::vector<std::string>{"1,32", "2,64"}));
}

// The README's mpirun recipe on one host (Open MPI's variables, rank 0 hosts the store).
TEST_F(TrainDistributedTest, MpirunRecipe) {
  if (RunShell("command -v mpirun").code != 0) GTEST_SKIP() << "openmpi-bin is not installed";
  std::vector<std::string> args{"train"};
  for (const auto& a : TinyRun(dir_ + "/run")) args.push_back(a);
  const auto r = RunShell(Command(
      "timeout 300 mpirun --allow-run-as-root --oversubscribe -np 2 -x MASTER_ADDR=127.0.0.1 -x "
      "MASTER_PORT=$((20000 + ($$ + 7919) % 20000)) " +
          Quote(VSL_BINARY),
      args));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("training complete: 2 updates, 64 steps"));
  EXPECT_EQ(MetricsRows(dir_ + "/run"), (std::vector<std::string>{"1,32", "2,64"}));
}

}  // namespace
}  // namespace vsl
