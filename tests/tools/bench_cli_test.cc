// `vsl bench` through the binary: `bench train` runs a few updates of a shipped config and
// prints where the time went (agents/trainer.h TrainProfile); bad input exits 2; `bench env`
// prints the bare solver's rate beside the env's.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "src/util/blas.h"
#include "tests/tools/cli_test_util.h"

namespace vsl {
namespace {

using ::testing::HasSubstr;
using testing::RunVsl;

const std::string kDefault = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";

TEST(BenchCli, TrainPrintsTheProfileOfEveryPart) {
  const auto r = RunVsl({"bench", "train", "--config", kDefault, "--updates", "2", "--set",
                         "train.eval_every_updates=1", "--set", "train.num_envs=4"});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("profile_updates=2\n"));
  for (const char* part :
       {"rollout_env", "rollout_policy", "rollout_buffer", "gae", "update_forward",
        "update_backward", "update_optimizer", "evaluate", "checkpoint", "other"}) {
    EXPECT_THAT(r.output, HasSubstr(std::string("profile_") + part + "_s=")) << part;
    EXPECT_THAT(r.output, HasSubstr(std::string("profile_") + part + "_pct=")) << part;
  }
  EXPECT_THAT(r.output, HasSubstr("train_steps_per_s="));
  EXPECT_THAT(r.output, HasSubstr("2 updates of 180 steps (4 envs"));
}

// Started without OPENBLAS_CORETYPE (ctest sets it for the tests), `vsl` re-executes itself
// with the pinned kernel: the learner's sgemm_ is the owned OpenBLAS running it.
TEST(BenchCli, TrainRunsTheOwnedBlasWithThePinnedKernel) {
  if (ExpectedBlasLibrary().empty()) GTEST_SKIP() << "built with -DVSL_OWN_BLAS=OFF";
  const auto r = testing::RunShell(
      "env -u OPENBLAS_CORETYPE -u VSL_BLAS_PINNED " + testing::Quote(VSL_BINARY) +
      " bench train --config " + testing::Quote(kDefault) + " --updates 1 --set train.num_envs=4");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("blas_sgemm_library=" + ExpectedBlasLibrary() + "\n"));
  if (std::string(PinnedBlasCoretype()).empty()) return;  // non-x86: no kernel pinned
  EXPECT_THAT(r.output, HasSubstr(std::string("blas_coretype=") + PinnedBlasCoretype() + "\n"));
  EXPECT_THAT(r.output, ::testing::Not(HasSubstr("not the owned BLAS")));
}

// A kernel inherited from the caller's environment is overridden (the bits must not depend
// on the shell: this project's sandbox exports OPENBLAS_CORETYPE=Haswell); VSL_BLAS_CORETYPE
// is how one asks for another kernel on purpose.
TEST(BenchCli, AnInheritedKernelIsOverriddenAndVslBlasCoretypeChoosesOne) {
  if (ExpectedBlasLibrary().empty() || std::string(PinnedBlasCoretype()).empty())
    GTEST_SKIP() << "no kernel pinned in this build";
  const std::string bench = testing::Quote(VSL_BINARY) + " bench train --config " +
                            testing::Quote(kDefault) + " --updates 1 --set train.num_envs=4";
  const auto inherited = testing::RunShell(
      "env -u VSL_BLAS_PINNED -u VSL_BLAS_CORETYPE OPENBLAS_CORETYPE=Core2 " + bench);
  ASSERT_EQ(inherited.code, 0) << inherited.output;
  EXPECT_THAT(inherited.output,
              HasSubstr(std::string("blas_coretype=") + PinnedBlasCoretype() + "\n"));
  const auto chosen = testing::RunShell(
      "env -u VSL_BLAS_PINNED OPENBLAS_CORETYPE=Prescott VSL_BLAS_CORETYPE=Core2 " + bench);
  ASSERT_EQ(chosen.code, 0) << chosen.output;
  EXPECT_THAT(chosen.output, HasSubstr("blas_coretype=Core2\n"));
}

// A kernel name that OpenBLAS does not know would silently run the CPU's own kernel (other
// bits): vsl refuses it, naming the variable.
TEST(BenchCli, AnUnknownVslBlasCoretypeExitsTwoNamingIt) {
  if (ExpectedBlasLibrary().empty() || std::string(PinnedBlasCoretype()).empty())
    GTEST_SKIP() << "no kernel pinned in this build";
  const auto r = testing::RunShell("env -u VSL_BLAS_PINNED VSL_BLAS_CORETYPE=NoSuchCore " +
                                   testing::Quote(VSL_BINARY) + " --version");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("VSL_BLAS_CORETYPE='NoSuchCore'"));
  const auto ok = testing::RunShell("env -u VSL_BLAS_PINNED VSL_BLAS_CORETYPE=core2 " +
                                    testing::Quote(VSL_BINARY) + " --version");
  EXPECT_EQ(ok.code, 0) << ok.output;
}

TEST(BenchCli, TrainBadInputExitsTwoNamingTheKey) {
  const auto k =
      RunVsl({"bench", "train", "--config", kDefault, "--updates", "1", "--set", "train.typo=1"});
  EXPECT_EQ(k.code, 2) << k.output;
  EXPECT_THAT(k.output, HasSubstr("train.typo"));
  const auto u = RunVsl({"bench", "train", "--config", kDefault, "--updates", "0"});
  EXPECT_EQ(u.code, 2) << u.output;
  const auto m = RunVsl({"bench", "train", "--updates", "1"});
  EXPECT_EQ(m.code, 2) << m.output;
  EXPECT_THAT(m.output, HasSubstr("--config"));
}

// `bench env` prints the env's rate and, from the same run, the bare solver's and their
// ratio, with the workload (issue 29).
TEST(BenchCli, EnvPrintsTheBareSolverBeside) {
  const auto r = RunVsl(
      {"bench", "env", "--config", kDefault, "--envs", "2", "--seconds", "0.01", "--threads", "1"});
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* key : {"\nenv_steps_per_s=", "\nbare_env_steps_per_s=", "\nenv_to_bare="})
    EXPECT_THAT("\n" + r.output, HasSubstr(key)) << key;
  EXPECT_THAT(r.output, HasSubstr("the bare solver (20 steps x 100 cells per env step"));
}

}  // namespace
}  // namespace vsl
