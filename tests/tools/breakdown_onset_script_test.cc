// scripts/breakdown_onset.py (issue 27's diagnosis tool) on a synthetic `vsl evaluate --out`
// file whose onsets, throughputs and actions are known: the minutes, the later / within /
// earlier classes, the --detail window and reaction, and its error paths. The file is
// written with the layout evaluate writes (/<controller>/episode_<k>/{x, density [T, cells],
// throughput [T], rho_b [T]}); the script reads it with h5dump (hdf5-tools, scripts/setup.sh).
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
using ::testing::Not;
using testing::Quote;
using testing::RunShell;

constexpr int kMinutes = 10;
// Cell centres: 8500 and 9300 lie outside the default zone [8600, 9200].
const std::vector<double> kX = {8500.0, 8700.0, 8900.0, 9100.0, 9300.0};

// One episode: the zone's mean density is zone_mean[t] (its three cells at -0.01, 0, +0.01
// around it), the cells outside the zone are jammed throughout (0.3: an onset at minute 0
// if the script read them), throughput is flow per minute and rho_b the policy's action.
void WriteEpisode(io::H5File& f, const std::string& group, const std::vector<double>& zone_mean,
                  double flow, const std::vector<double>& rho_b) {
  std::vector<double> density;
  for (double m : zone_mean) {
    for (double c : {0.3, m - 0.01, m, m + 0.01, 0.3}) density.push_back(c);
  }
  f.WriteDataset1D(group + "/x", kX, "m");
  f.WriteDataset2D(group + "/density", density, zone_mean.size(), kX.size(), "veh/m");
  f.WriteDataset1D(group + "/throughput", std::vector<double>(zone_mean.size(), flow), "veh");
  f.WriteDataset1D(group + "/rho_b", rho_b, "veh/m");
}

// The zone's mean: 0.10 before warn_min, 0.13 from it, 0.16 (broken down) from onset_min.
std::vector<double> Zone(int warn_min, int onset_min) {
  std::vector<double> z(kMinutes);
  for (int t = 0; t < kMinutes; ++t) z[t] = t >= onset_min ? 0.16 : (t >= warn_min ? 0.13 : 0.10);
  return z;
}

class BreakdownOnsetScript : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/vsl_onset_" + std::to_string(::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    file_ = dir_ + "/run.h5";
    auto f = io::H5File::Create(file_);
    const std::vector<double> constant(kMinutes, 0.26);
    // Episode 0: the policy breaks down at minute 8 (warned at 6), the constant at 4: later,
    // 110%. Its rho_b: 0.25, 0.28 at minutes 3-4, 0.25 to minute 7, 0.21 from minute 8.
    std::vector<double> rho0 = {0.25, 0.25, 0.25, 0.28, 0.28, 0.25, 0.25, 0.25, 0.21, 0.21};
    WriteEpisode(f, "/policy/episode_0", Zone(6, 8), 11.0, rho0);
    WriteEpisode(f, "/constant_0.26/episode_0", Zone(2, 4), 10.0, constant);
    // Episode 1: both at minute 5 (within the 2 min slack), 100%; the policy never reacts.
    WriteEpisode(f, "/policy/episode_1", Zone(4, 5), 10.0, constant);
    WriteEpisode(f, "/constant_0.26/episode_1", Zone(3, 5), 10.0, constant);
    // Episode 2: the policy at minute 2, the constant at 6: earlier, 95%.
    WriteEpisode(f, "/policy/episode_2", Zone(1, 2), 9.5, std::vector<double>(kMinutes, 0.2));
    WriteEpisode(f, "/constant_0.26/episode_2", Zone(5, 6), 10.0, constant);
    f.Close();
  }
  void TearDown() override { fs::remove_all(dir_); }

  static testing::Result Script(const std::string& args) {
    return RunShell("python3 " +
                    Quote(std::string(VSL_SOURCE_DIR) + "/scripts/breakdown_onset.py") + " " +
                    args);
  }

  std::string dir_, file_;
};

TEST_F(BreakdownOnsetScript, ClassifiesTheOnsetsOfTheZoneCellsOnly) {
  const auto r = Script(Quote(file_));
  ASSERT_EQ(r.code, 0) << r.output;
  // Means over the three episodes: policy (8 + 5 + 2) / 3, constant (4 + 5 + 6) / 3.
  EXPECT_THAT(r.output, HasSubstr(file_ + ": onset policy 5.0 min, constant_0.26 5.0 min; "
                                          "later 1 (110.00%), within 1 (100.00%), "
                                          "earlier 1 (95.00%)"))
      << r.output;
  EXPECT_THAT(r.output, Not(HasSubstr("pooled"))) << "one file has nothing to pool";
}

TEST_F(BreakdownOnsetScript, DetailGivesTheWindowBeforeTheOnsetAndTheReaction) {
  const auto r = Script("--detail " + Quote(file_));
  ASSERT_EQ(r.code, 0) << r.output;
  // Episode 0: minutes 3-7 before the onset hold 0.28, 0.28, 0.25, 0.25, 0.25 (mean 0.262,
  // 2 of 5 at or above the 0.2718 floor); the zone passes 0.12 at minute 6 and rho_b falls
  // below 0.22 at minute 8: a reaction of 2 minutes.
  EXPECT_THAT(r.output, HasSubstr("episode 0: onset policy 8, constant_0.26 4, 110.00%; before "
                                  "it rho_b 0.262, at the floor 40%, reaction 2 min"))
      << r.output;
  // Episode 1 never goes below 0.22; episode 2 is below it from the start (warned at 1).
  EXPECT_THAT(r.output, HasSubstr("episode 1: onset policy 5, constant_0.26 5, 100.00%; before "
                                  "it rho_b 0.260, at the floor 0%, reaction - min"));
  EXPECT_THAT(r.output, HasSubstr("episode 2: onset policy 2, constant_0.26 6, 95.00%; before "
                                  "it rho_b 0.200, at the floor 0%, reaction 0 min"));
  // A second copy of the file pools six episodes.
  fs::copy_file(file_, dir_ + "/again.h5");
  const auto two = Script(Quote(file_) + " " + Quote(dir_ + "/again.h5"));
  ASSERT_EQ(two.code, 0) << two.output;
  EXPECT_THAT(two.output,
              HasSubstr("pooled: later 2 (110.00%), within 2 (100.00%), earlier 2 (95.00%)"));
}

TEST_F(BreakdownOnsetScript, AThresholdAboveTheJamFindsNoOnset) {
  // No minute exceeds 0.2: every onset is the episode's length, all within the slack.
  const auto r = Script("--threshold 0.2 " + Quote(file_));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("onset policy 10.0 min, constant_0.26 10.0 min; later 0, "
                                  "within 3 (101.67%), earlier 0"));
}

TEST_F(BreakdownOnsetScript, MissingFileOrBaselineIsNamed) {
  const auto missing = Script(Quote(dir_ + "/none.h5"));
  EXPECT_NE(missing.code, 0);
  EXPECT_THAT(missing.output, HasSubstr(dir_ + "/none.h5: no such file"));
  const auto baseline = Script("--baseline constant_0.3 " + Quote(file_));
  EXPECT_NE(baseline.code, 0);
  EXPECT_THAT(baseline.output, HasSubstr("no dataset /constant_0.3/episode_0/throughput"));
}

}  // namespace
}  // namespace vsl
