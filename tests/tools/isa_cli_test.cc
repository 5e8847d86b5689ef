// Instruction-set paths through the binary (src/model/isa.h): `vsl bench simulator` says
// which path ran and --isa / VSL_ISA force one; a path this CPU or binary lacks is refused
// with exit 2; and `vsl simulate` and a short `vsl train` give bit-identical outputs on
// every available path.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "src/io/hdf5_io.h"
#include "src/model/isa.h"
#include "tests/tools/cli_test_util.h"

namespace vsl {
namespace {

namespace fs = std::filesystem;
using model::Isa;
using ::testing::HasSubstr;
using testing::Quote;
using testing::Result;
using testing::RunShell;
using testing::Slurp;

const std::string kConfigs = std::string(VSL_SOURCE_DIR) + "/configs/";
constexpr Isa kAll[] = {Isa::kBaseline, Isa::kAvx2, Isa::kAvx512, Isa::kNative};

// `VSL_ISA=<isa> vsl args...` ("" leaves VSL_ISA unset).
Result RunWithIsa(const std::string& isa, const std::vector<std::string>& args) {
  std::string cmd = isa.empty() ? "env -u VSL_ISA " : "env VSL_ISA=" + Quote(isa) + " ";
  cmd += Quote(VSL_BINARY);
  for (const auto& a : args) cmd += " " + Quote(a);
  return RunShell(cmd);
}

const std::vector<std::string> kBench = {"bench", "simulator", "--envs", "2",         "--cells",
                                         "64",    "--avs",     "3",      "--seconds", "2"};

class IsaCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/vsl_isa_cli_" + std::to_string(::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string dir_;
};

TEST_F(IsaCliTest, BenchRunsTheBestPathAndSaysSo) {
  const Result r = RunWithIsa("", kBench);
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string best = model::IsaName(model::BestIsa());
  EXPECT_THAT(r.output, HasSubstr("\nisa=" + best + "\n"));
  EXPECT_THAT(r.output, HasSubstr("\nbare_isa=" + best + "\n"));
  EXPECT_THAT(r.output, HasSubstr(best + " path:"));
}

TEST_F(IsaCliTest, EnvironmentAndOptionForceAPath) {
  const std::string best = model::IsaName(model::BestIsa());
  for (Isa isa : model::AvailableIsas()) {
    const std::string name = model::IsaName(isa);
    const Result env = RunWithIsa(name, kBench);
    ASSERT_EQ(env.code, 0) << env.output;
    EXPECT_THAT(env.output, HasSubstr("\nisa=" + name + "\n"));
    // The bare reference loop stays on the best path whatever the batch runs.
    EXPECT_THAT(env.output, HasSubstr("\nbare_isa=" + best + "\n"));
    std::vector<std::string> args = kBench;
    args.insert(args.end(), {"--isa", name});
    const Result opt = RunWithIsa("", args);
    ASSERT_EQ(opt.code, 0) << opt.output;
    EXPECT_THAT(opt.output, HasSubstr("\nisa=" + name + "\n"));
  }
}

TEST_F(IsaCliTest, MissingOrUnknownPathIsRefusedWithExit2) {
  int refused = 0;
  for (Isa isa : kAll) {
    if (model::IsaAvailable(isa)) continue;
    ++refused;
    const std::string name = model::IsaName(isa);
    // The variable is checked at start-up, before any command runs.
    const Result env = RunWithIsa(name, {"--version"});
    EXPECT_EQ(env.code, 2) << env.output;
    EXPECT_THAT(env.output, HasSubstr("VSL_ISA=" + name));
    EXPECT_THAT(env.output, HasSubstr("available: " + model::AvailableIsaList()));
    std::vector<std::string> args = kBench;
    args.insert(args.end(), {"--isa", name});
    const Result opt = RunWithIsa("", args);
    EXPECT_EQ(opt.code, 2) << opt.output;
    EXPECT_THAT(opt.output, HasSubstr("bench.isa"));
    EXPECT_THAT(opt.output, HasSubstr(name));
  }
  EXPECT_GE(refused, 1);  // native in a portable build, the others in a native one
  const Result bad = RunWithIsa("sse9", {"--version"});
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_THAT(bad.output, HasSubstr("VSL_ISA"));
  EXPECT_THAT(bad.output, HasSubstr("sse9"));
  const Result bad_opt = RunWithIsa("", {"bench", "simulator", "--isa", "sse9"});
  EXPECT_EQ(bad_opt.code, 2) << bad_opt.output;
  EXPECT_THAT(bad_opt.output, HasSubstr("sse9"));
}

uint64_t Bits(double x) {
  uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

// A corridor with a dynamic zone and AVs, 5 simulated minutes, on each path: every
// dataset of the output is the same bit for bit.
TEST_F(IsaCliTest, SimulateGivesTheSameBitsOnEveryPath) {
  const std::vector<std::string> datasets = {"/density",     "/speed",         "/av/position",
                                             "/av/speed",    "/counts/inflow", "/counts/outflow",
                                             "/counts/queue"};
  std::vector<std::vector<double>> ref;
  for (Isa isa : model::AvailableIsas()) {
    const std::string name = model::IsaName(isa);
    const std::string out = dir_ + "/" + name + ".h5";
    const Result r = RunWithIsa(name, {"simulate", "--config", kConfigs + "corridor.toml", "--set",
                                       "sim.t_final_s=300", "--out", out});
    ASSERT_EQ(r.code, 0) << r.output;
    const io::H5File f = io::H5File::Open(out);
    std::vector<std::vector<double>> got;
    for (const auto& ds : datasets) got.push_back(f.ReadDataset(ds).data);
    if (ref.empty()) {
      ref = got;
      ASSERT_GT(ref[2].size(), 0u) << "no AVs in the run";
      continue;
    }
    for (size_t k = 0; k < datasets.size(); ++k) {
      ASSERT_EQ(got[k].size(), ref[k].size()) << name << " " << datasets[k];
      for (size_t j = 0; j < got[k].size(); ++j) {
        ASSERT_EQ(Bits(got[k][j]), Bits(ref[k][j]))
            << name << " " << datasets[k] << "[" << j << "]: " << got[k][j] << " vs " << ref[k][j];
      }
    }
  }
}

// metrics.csv without the wall-clock columns (steps_per_s, wall_s), named in the header.
std::string WithoutWallClock(const std::string& csv) {
  std::istringstream in(csv);
  std::string line, out;
  std::vector<bool> keep;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) cells.push_back(c);
    if (keep.empty()) {
      for (const auto& h : cells) keep.push_back(h != "steps_per_s" && h != "wall_s");
    }
    for (size_t k = 0; k < cells.size(); ++k) {
      if (k < keep.size() && keep[k]) out += cells[k] + ",";
    }
    out += "\n";
  }
  return out;
}

// A short training run (the default config: PPO on the PDE env, with evaluations) on each
// path gives the same metrics.csv (but for the wall-clock columns) and eval.csv. The
// trainer promises bit-identical results only for a fixed thread count (agents/trainer.h,
// train.threads), so every run uses the config's count.
TEST_F(IsaCliTest, TrainingIsTheSameOnEveryPath) {
  std::string ref_metrics, ref_eval;
  for (Isa isa : model::AvailableIsas()) {
    const std::string name = model::IsaName(isa);
    const std::string run = dir_ + "/run_" + name;
    const Result r =
        RunWithIsa(name, {"train", "--config", kConfigs + "default.toml", "--set",
                          "output.run_dir=\"" + run + "\"", "--set", "train.num_envs=2", "--set",
                          "train.n_steps=8", "--set", "train.minibatches=2", "--set",
                          "train.total_steps=48", "--set", "train.eval_every_updates=1", "--set",
                          "train.eval_episodes=1", "--set", "train.checkpoint_every_updates=0"});
    ASSERT_EQ(r.code, 0) << r.output;
    const std::string metrics = WithoutWallClock(Slurp(run + "/metrics.csv"));
    const std::string eval = Slurp(run + "/eval.csv");
    ASSERT_EQ(std::count(metrics.begin(), metrics.end(), '\n'), 4) << metrics;  // header + 3
    ASSERT_GE(std::count(eval.begin(), eval.end(), '\n'), 2) << eval;
    if (ref_metrics.empty()) {
      ref_metrics = metrics;
      ref_eval = eval;
      continue;
    }
    EXPECT_EQ(metrics, ref_metrics) << name;
    EXPECT_EQ(eval, ref_eval) << name;
  }
}

// train.threads: the env steps its envs on that many threads and the flat learner runs the
// actor's and the critic's passes as two tasks; neither changes an operation, so 1 and 2
// threads give the same metrics.csv and eval.csv (README "Performance").
TEST_F(IsaCliTest, TrainingIsTheSameAtOneAndTwoThreads) {
  std::string ref_metrics, ref_eval;
  for (const char* threads : {"1", "2"}) {
    const std::string run = dir_ + "/run_threads_" + threads;
    const Result r = RunWithIsa("", {"train",
                                     "--config",
                                     kConfigs + "default.toml",
                                     "--set",
                                     "output.run_dir=\"" + run + "\"",
                                     "--set",
                                     "train.num_envs=4",
                                     "--set",
                                     "train.n_steps=8",
                                     "--set",
                                     "train.minibatches=2",
                                     "--set",
                                     "train.total_steps=96",
                                     "--set",
                                     "train.eval_every_updates=2",
                                     "--set",
                                     "train.eval_episodes=2",
                                     "--set",
                                     "train.checkpoint_every_updates=0",
                                     "--set",
                                     std::string("train.threads=") + threads});
    ASSERT_EQ(r.code, 0) << r.output;
    const std::string metrics = WithoutWallClock(Slurp(run + "/metrics.csv"));
    const std::string eval = Slurp(run + "/eval.csv");
    ASSERT_EQ(std::count(metrics.begin(), metrics.end(), '\n'), 4) << metrics;  // header + 3
    if (ref_metrics.empty()) {
      ref_metrics = metrics;
      ref_eval = eval;
      continue;
    }
    EXPECT_EQ(metrics, ref_metrics);
    EXPECT_EQ(eval, ref_eval);
  }
}

// LibTorch picks its elementwise kernels per CPU (ATEN_CPU_CAPABILITY: default, avx2,
// avx512); with the flat learner the rollouts, bootstraps, evaluations and the noise run the
// flat code (agents/flat_learner.h), so a training (16 envs: torch::randn's vectorised size)
// gives the same metrics.csv and eval.csv whichever ATen path this CPU offers.
TEST_F(IsaCliTest, TrainingIsTheSameOnEveryAtenCapability) {
  std::vector<std::string> caps = {"default"};
  if (__builtin_cpu_supports("avx2")) caps.push_back("avx2");
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq"))
    caps.push_back("avx512");
  std::string ref_metrics, ref_eval;
  for (const std::string& cap : caps) {
    const std::string run = dir_ + "/run_aten_" + cap;
    std::string cmd = "env ATEN_CPU_CAPABILITY=" + cap + " " + Quote(VSL_BINARY);
    for (const std::string& a :
         {std::string("train"), std::string("--config"), kConfigs + "default.toml",
          std::string("--set"), "output.run_dir=\"" + run + "\"", std::string("--set"),
          std::string("train.num_envs=16"), std::string("--set"), std::string("train.n_steps=4"),
          std::string("--set"), std::string("train.minibatches=2"), std::string("--set"),
          std::string("train.total_steps=128"), std::string("--set"),
          std::string("train.eval_every_updates=1"), std::string("--set"),
          std::string("train.eval_episodes=1"), std::string("--set"),
          std::string("train.checkpoint_every_updates=0")})
      cmd += " " + Quote(a);
    const Result r = RunShell(cmd);
    ASSERT_EQ(r.code, 0) << r.output;
    const std::string metrics = WithoutWallClock(Slurp(run + "/metrics.csv"));
    const std::string eval = Slurp(run + "/eval.csv");
    ASSERT_EQ(std::count(metrics.begin(), metrics.end(), '\n'), 3) << metrics;  // header + 2
    if (ref_metrics.empty()) {
      ref_metrics = metrics;
      ref_eval = eval;
      continue;
    }
    EXPECT_EQ(metrics, ref_metrics) << cap;
    EXPECT_EQ(eval, ref_eval) << cap;
  }
}

}  // namespace
}  // namespace vsl
