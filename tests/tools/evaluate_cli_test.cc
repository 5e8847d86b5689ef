// End-to-end tests of the learning pipeline through the binary: a tiny `vsl train` run on
// the shipped default config, `vsl export`, `vsl evaluate` with baselines, a checkpoint and
// an exported policy (machine-readable lines, HDF5 layout, PNG figures) and its error paths.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "src/io/hdf5_io.h"
#include "tests/tools/cli_test_util.h"

namespace vsl {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::RunVsl;

const std::string kDefault = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";

class LearningPipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(::testing::TempDir() + "/vsl_eval_cli_" + std::to_string(::getpid()));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    // 2 updates of 2 envs x 8 steps: seconds, and every artefact of a real run.
    const auto r =
        RunVsl({"train", "--config", kDefault, "--set", "output.run_dir=\"" + Run() + "\"", "--set",
                "train.num_envs=2", "--set", "train.n_steps=8", "--set", "train.minibatches=2",
                "--set", "train.total_steps=32", "--set", "train.eval_every_updates=1", "--set",
                "train.eval_episodes=1", "--set", "train.checkpoint_every_updates=1"});
    ASSERT_EQ(r.code, 0) << r.output;
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string P(const std::string& name) { return *dir_ + "/" + name; }
  static std::string Run() { return P("run"); }
  static std::string* dir_;
};
std::string* LearningPipelineTest::dir_ = nullptr;

TEST_F(LearningPipelineTest, TrainWritesTheRunDirectory) {
  for (const char* f : {"config.toml", "metrics.csv", "eval.csv", "best.pt", "ckpt_2.pt"})
    EXPECT_TRUE(fs::exists(fs::path(Run()) / f)) << f;
  // A finished run directory is never overwritten by a new run.
  const auto again =
      RunVsl({"train", "--config", kDefault, "--set", "output.run_dir=\"" + Run() + "\""});
  EXPECT_EQ(again.code, 2) << again.output;
  EXPECT_THAT(again.output, HasSubstr("output.run_dir"));
}

TEST(EvaluateCli, SweepAndConstantOffReportOffOnce) {
  // With the "off" band the sweep includes constant:off; asking for it by name as well
  // reports it once (the archive refuses a controller twice).
  const std::string out =
      ::testing::TempDir() + "/vsl_eval_off_once_" + std::to_string(::getpid()) + ".h5";
  const auto ev =
      RunVsl({"evaluate", "--config", kDefault, "--set", "action.off_band_veh_per_m=0.02",
              "--baseline", "sweep", "--baseline", "constant:off", "--sweep-points", "2",
              "--episodes", "1", "--seed", "7", "--no-figures", "--out", out});
  ASSERT_EQ(ev.code, 0) << ev.output;
  const std::string line = "controller=constant:off ";
  const std::size_t first = ev.output.find(line);
  ASSERT_NE(first, std::string::npos) << ev.output;
  EXPECT_EQ(ev.output.find(line, first + 1), std::string::npos) << ev.output;
  EXPECT_EQ(io::H5File::Open(out).ReadTable("/summary").rows.size(), 3u);  // 2 points + off
  fs::remove(out);
}

TEST_F(LearningPipelineTest, EvaluateBaselinesCheckpointAndPolicy) {
  const std::string policy = P("policy.pt");
  const auto ex = RunVsl({"export", "--checkpoint", Run(), "--out", policy});
  ASSERT_EQ(ex.code, 0) << ex.output;
  ASSERT_TRUE(fs::exists(policy));

  const std::string out = P("e.h5");
  const auto ev = RunVsl({"evaluate", "--config", kDefault, "--policy", policy, "--baseline",
                          "none", "--baseline", "constant:0.15", "--episodes", "2", "--seed", "7",
                          "--out", out, "--run-dir", Run()});
  ASSERT_EQ(ev.code, 0) << ev.output;
  for (const char* c : {"controller=none ", "controller=constant:0.15 ", "controller=policy "})
    EXPECT_THAT(ev.output, HasSubstr(c));
  EXPECT_THAT(ev.output, HasSubstr("throughput_veh_per_h="));
  EXPECT_THAT(ev.output, HasSubstr("speed_std_mps="));
  EXPECT_THAT(ev.output, HasSubstr("travel_time_h="));

  io::H5File f = io::H5File::Open(out);
  const io::H5Table summary = f.ReadTable("/summary");
  ASSERT_EQ(summary.rows.size(), 3u);
  for (const char* g : {"/none/episode_0", "/constant_0.15/episode_1", "/policy/episode_0"}) {
    const std::string grp = g;
    const io::H5Dataset d = f.ReadDataset(grp + "/density");
    const io::H5Dataset u = f.ReadDataset(grp + "/target_speed");
    ASSERT_EQ(d.dims.size(), 2u) << g;
    EXPECT_EQ(d.dims, u.dims) << g;
    EXPECT_GT(d.dims[0], 2u);
    EXPECT_TRUE(f.Exists(grp + "/av/position")) << g;
  }
  EXPECT_THAT(f.ReadStringAttr("/", "config"), HasSubstr("[road]"));
  // Figures: heatmaps per controller and the learning curve of the run directory.
  for (const char* png : {"e_none_speed.png", "e_policy_speed.png", "e_policy_target_speed.png",
                          "e_learning_curve.png"})
    EXPECT_GT(fs::file_size(P(png)), 1000u) << png;

  // A checkpoint evaluates exactly like its exported policy (same seed, same episodes).
  const auto ck =
      RunVsl({"evaluate", "--config", kDefault, "--checkpoint", Run(), "--baseline", "none",
              "--episodes", "2", "--seed", "7", "--out", P("c.h5"), "--no-figures"});
  ASSERT_EQ(ck.code, 0) << ck.output;
  auto policy_line = [](const std::string& s) {
    const auto a = s.find("controller=policy ");
    return a == std::string::npos ? std::string() : s.substr(a, s.find('\n', a) - a);
  };
  EXPECT_FALSE(policy_line(ev.output).empty());
  EXPECT_EQ(policy_line(ev.output), policy_line(ck.output));
}

TEST_F(LearningPipelineTest, EvaluateBadInputExitsTwoWithoutOutput) {
  const std::string out = P("bad.h5");
  const std::vector<std::vector<std::string>> cases = {
      {"--baseline", "constant:abc"},     {"--baseline", "sometimes"},
      {"--policy", P("missing.pt")},      {"--set", "control.interval_s=-1"},
      {"--set", "control.no_such_key=1"},
  };
  for (const auto& extra : cases) {
    std::vector<std::string> args = {"evaluate", "--config", kDefault, "--out", out};
    args.insert(args.end(), extra.begin(), extra.end());
    const auto r = RunVsl(args);
    EXPECT_EQ(r.code, 2) << extra.back() << ": " << r.output;
    EXPECT_FALSE(fs::exists(out)) << extra.back();
  }
  // A constant outside the action bounds is refused, naming the bound, not clipped.
  const auto c =
      RunVsl({"evaluate", "--config", kDefault, "--baseline", "constant:0.335", "--out", out});
  EXPECT_EQ(c.code, 2) << c.output;
  EXPECT_THAT(c.output, HasSubstr("action.rho_b_max_veh_per_m"));
  EXPECT_FALSE(fs::exists(out));
  // A policy whose observation points differ from the config's is refused, never reused.
  const auto r =
      RunVsl({"evaluate", "--config", kDefault, "--set", "observation.offsets_m=[-1000.0, 0.0]",
              "--checkpoint", Run(), "--out", out});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("offsets"));
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace vsl
