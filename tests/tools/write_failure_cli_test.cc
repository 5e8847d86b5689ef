// Outputs on a full disk (issue 12): `vsl simulate`, `evaluate` and `train` exit 1 with a
// clear message and leave nothing under the final name (and no temporary behind). The disk
// is full in two ways: a tiny tmpfs (ENOSPC; needs root and mount, else skipped) and a file
// size limit (`ulimit -f` with SIGXFSZ ignored: EFBIG, works for any user).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "tests/tools/cli_test_util.h"

namespace vsl {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::Quote;

const std::string kDefault = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";
const std::string kCorridor = std::string(VSL_SOURCE_DIR) + "/configs/corridor.toml";

// Runs vsl with a file-size limit of `blocks` (sh's ulimit -f units) and SIGXFSZ ignored.
testing::Result RunLimited(int blocks, const std::vector<std::string>& args) {
  std::string cmd = "trap '' XFSZ; ulimit -f " + std::to_string(blocks) + "; exec " +
                    Quote(VSL_BINARY);
  for (const auto& a : args) cmd += " " + Quote(a);
  return testing::RunShell("sh -c " + Quote(cmd));
}

// No file in dir but those listed (the run directory's survivors, for train).
std::vector<std::string> Files(const std::string& dir) {
  std::vector<std::string> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  return out;
}

class WriteFailureTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/vsl_full_" + std::to_string(::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (mounted_) ::umount(dir_.c_str());
    fs::remove_all(dir_);
  }
  // A 64 KiB tmpfs on dir_; false when this user cannot mount.
  bool MountTiny() {
    mounted_ = ::geteuid() == 0 && ::mount("tmpfs", dir_.c_str(), "tmpfs", 0, "size=64k") == 0;
    return mounted_;
  }
  std::string dir_;
  bool mounted_ = false;
};

TEST_F(WriteFailureTest, SimulateOnFullDiskExitsOneWithoutPartialFile) {
  const std::string out = dir_ + "/sim.h5";
  const auto r = RunLimited(40, {"simulate", "--config", kCorridor, "--out", out});
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("write failed"));
  EXPECT_THAT(r.output, HasSubstr("sim.h5"));
  EXPECT_TRUE(Files(dir_).empty()) << ::testing::PrintToString(Files(dir_));
}

TEST_F(WriteFailureTest, EvaluateOnTinyTmpfsExitsOneWithoutPartialFile) {
  if (!MountTiny()) GTEST_SKIP() << "needs root and mount(2) for a tmpfs";
  const std::string out = dir_ + "/eval.h5";
  const auto r = testing::RunVsl({"evaluate", "--config", kDefault, "--episodes", "2", "--out",
                                  out, "--no-figures"});
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("No space left on device"));
  EXPECT_TRUE(Files(dir_).empty()) << ::testing::PrintToString(Files(dir_));
}

TEST_F(WriteFailureTest, EvaluateUnderFileSizeLimitExitsOne) {
  const std::string out = dir_ + "/eval.h5";
  const auto r = RunLimited(40, {"evaluate", "--config", kDefault, "--episodes", "2", "--out",
                                 out, "--no-figures"});
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("write failed"));
  EXPECT_TRUE(Files(dir_).empty()) << ::testing::PrintToString(Files(dir_));
}

TEST_F(WriteFailureTest, TrainOnFullDiskExitsOneKeepingOnlyCompleteFiles) {
  const std::string run = dir_ + "/run";
  // Small files (config, CSV headers) fit; the first checkpoint does not.
  const auto r = RunLimited(100, {"train", "--config", kDefault, "--set",
                                  "output.run_dir=\"" + run + "\"", "--set", "train.num_envs=2",
                                  "--set", "train.n_steps=8", "--set", "train.minibatches=2",
                                  "--set", "train.total_steps=64", "--set",
                                  "train.checkpoint_every_updates=1", "--set",
                                  "train.eval_every_updates=1", "--set", "train.eval_episodes=1"});
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("ckpt_1.pt: write failed"));
  for (const std::string& f : Files(run)) {
    EXPECT_TRUE(f == "config.toml" || f == "metrics.csv" || f == "eval.csv") << f;
    EXPECT_EQ(f.find(".tmp"), std::string::npos) << f;
  }
  // metrics.csv holds only whole rows (each ends with a newline).
  const std::string m = testing::Slurp(run + "/metrics.csv");
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m.back(), '\n');
}

}  // namespace
}  // namespace vsl
