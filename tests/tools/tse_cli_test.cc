// End-to-end tests of `vsl tse` (dataset, train, export, eval) and of the predictor in the
// loop (`vsl evaluate --set observation.predictor=...`, `vsl plan --tse-predictor`): exit
// codes, layouts, and bad dataset / predictor files named with their field (exit 2).
#include <H5Cpp.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "src/io/hdf5_io.h"
#include "tests/tools/cli_test_util.h"

namespace vsl {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::RunShell;
using testing::RunVsl;

const std::string kTse = std::string(VSL_SOURCE_DIR) + "/configs/tse.toml";
const std::string kDefault = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";
const std::string kPlanner = std::string(VSL_SOURCE_DIR) + "/configs/planner.toml";

class TseCliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(::testing::TempDir() + "/vsl_tse_cli_" + std::to_string(::getpid()));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    auto r = RunVsl(
        {"tse", "dataset", "--config", kTse, "--days", "4", "--seed", "3", "--out", P("d.h5")});
    ASSERT_EQ(r.code, 0) << r.output;
    // A tiny network, one epoch: seconds.
    r = RunVsl({"tse", "train", "--config", kTse, "--data", P("d.h5"), "--quiet", "--set",
                "tse.output.run_dir=\"" + P("run") + "\"", "--set", "tse.train.epochs=1", "--set",
                "tse.model.d_model=8", "--set", "tse.model.heads=2", "--set", "tse.model.layers=1",
                "--set", "tse.model.ffn_dim=8"});
    ASSERT_EQ(r.code, 0) << r.output;
    r = RunVsl({"tse", "export", "--checkpoint", P("run"), "--out", P("p.pt")});
    ASSERT_EQ(r.code, 0) << r.output;
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string P(const std::string& name) { return *dir_ + "/" + name; }
  static std::string* dir_;
};
std::string* TseCliTest::dir_ = nullptr;

TEST_F(TseCliTest, DatasetLayout) {
  const io::H5File f = io::H5File::Open(P("d.h5"));
  const io::H5Dataset s = f.ReadDataset("/speed_mps");
  ASSERT_EQ(s.dims.size(), 3u);
  EXPECT_EQ(s.dims[1], 6u);
  EXPECT_EQ(s.dims[2], 25u);
  EXPECT_EQ(f.ReadDataset("/frontier").dims, (std::vector<size_t>{s.dims[0], 25}));
  EXPECT_EQ(f.ReadDataset("/target_speed_mps").dims, (std::vector<size_t>{s.dims[0], 25}));
  EXPECT_EQ(f.ReadDataset("/time_of_day_s").dims, (std::vector<size_t>{s.dims[0]}));
  EXPECT_EQ(f.ReadDataset("/day").dims, (std::vector<size_t>{s.dims[0]}));
  EXPECT_EQ(f.ReadDataset("/segment_position_m").data.front(), 200.0);
  EXPECT_EQ(f.ReadStringAttr("/", "format"), "vsl-tse-dataset");
  EXPECT_DOUBLE_EQ(f.ReadDoubleAttr("/", "horizon_s"), 180.0);
  // 4 mornings of 91 one-minute snapshots: 91 - 5 - 3 windows each.
  EXPECT_EQ(s.dims[0], 4u * 83u);
}

TEST_F(TseCliTest, RunDirectoryAndEval) {
  for (const char* f : {"config.toml", "metrics.csv", "eval.csv", "best.pt", "ckpt_1.pt"})
    EXPECT_TRUE(fs::exists(fs::path(P("run")) / f)) << f;
  const auto r = RunVsl({"tse", "eval", "--data", P("d.h5"), "--predictor", P("p.pt")});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("method=persistence "));
  EXPECT_THAT(r.output, HasSubstr("method=constant_velocity "));
  EXPECT_THAT(r.output, HasSubstr("method=predictor "));
  EXPECT_THAT(r.output, HasSubstr("speed_mae_mps="));
}

TEST_F(TseCliTest, BadDatasetFilesExit2NamingFileAndField) {
  {
    std::ofstream(P("junk.h5")) << "not hdf5";
    const auto r = RunVsl({"tse", "eval", "--data", P("junk.h5")});
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_THAT(r.output, HasSubstr(P("junk.h5")));
  }
  fs::copy_file(P("d.h5"), P("noday.h5"), fs::copy_options::overwrite_existing);
  {
    H5::H5File f(P("noday.h5"), H5F_ACC_RDWR);
    H5Ldelete(f.getId(), "/day", H5P_DEFAULT);
  }
  auto r = RunVsl({"tse", "eval", "--data", P("noday.h5")});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr(P("noday.h5") + ": dataset '/day': missing"));
  r = RunVsl({"tse", "train", "--config", kTse, "--data", P("noday.h5"), "--set",
              "tse.output.run_dir=\"" + P("never") + "\""});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_FALSE(fs::exists(P("never")));
  r = RunVsl({"tse", "eval", "--data", P("d.h5"), "--config", kTse, "--set", "tse.model.bogus=1"});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("tse.model.bogus"));
}

TEST_F(TseCliTest, BadPredictorFilesExit2NamingFileAndField) {
  std::ofstream(P("junk.pt")) << "not a TorchScript archive";
  auto r = RunVsl({"tse", "eval", "--data", P("d.h5"), "--predictor", P("junk.pt")});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr(P("junk.pt")));
  // A buffer policy is TorchScript too, but not a TSE predictor.
  ASSERT_EQ(RunVsl({"plan", "--write-demo-policy", P("policy.pt")}).code, 0);
  r = RunVsl({"tse", "eval", "--data", P("d.h5"), "--predictor", P("policy.pt")});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("missing attribute 'segment_position_m'"));
  r = RunVsl({"evaluate", "--config", kDefault, "--set", "observation.latency_s=180", "--set",
              "observation.predictor=\"" + P("policy.pt") + "\"", "--episodes", "1", "--out",
              P("e.h5"), "--no-figures"});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("observation.predictor"));
  EXPECT_FALSE(fs::exists(P("e.h5")));
  // A missing predictor file (issue 27): exit 2 naming the key and the file.
  r = RunVsl({"evaluate", "--config", kDefault, "--set", "observation.latency_s=180", "--set",
              "observation.predictor=\"" + P("absent.pt") + "\"", "--episodes", "1", "--out",
              P("e.h5"), "--no-figures"});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("key 'observation.predictor'"));
  EXPECT_THAT(r.output, HasSubstr(P("absent.pt")));
  EXPECT_FALSE(fs::exists(P("e.h5")));
  // ... and in `vsl train`, before the run directory is made.
  r = RunVsl({"train", "--config", kDefault, "--quiet", "--set",
              "observation.predictor=\"" + P("absent.pt") + "\"", "--set",
              "output.run_dir=\"" + P("never_run") + "\""});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("key 'observation.predictor'"));
  EXPECT_THAT(r.output, HasSubstr(P("absent.pt")));
  EXPECT_FALSE(fs::exists(P("never_run")));
}

// `vsl train` loads the predictor into its envs (issue 27 item 3): without it the env
// rejects a predictor path, so a finished run with its evaluation shows the forecast was
// in the loop of the rollouts and of the trainer's evaluations.
TEST_F(TseCliTest, TrainWithThePredictorInTheLoop) {
  const auto r = RunVsl({"train",  "--config",
                         kDefault, "--quiet",
                         "--set",  "observation.latency_s=180",
                         "--set",  "observation.predictor=\"" + P("p.pt") + "\"",
                         "--set",  "episode.duration_s=600",
                         "--set",  "output.run_dir=\"" + P("pred_run") + "\"",
                         "--set",  "train.num_envs=2",
                         "--set",  "train.n_steps=8",
                         "--set",  "train.minibatches=2",
                         "--set",  "train.total_steps=32",
                         "--set",  "train.eval_every_updates=2",
                         "--set",  "train.eval_episodes=1"});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("vsl train: observation.predictor "));
  EXPECT_TRUE(fs::exists(P("pred_run") + "/eval.csv"));
}

TEST_F(TseCliTest, EvaluateWithThePredictorInTheLoop) {
  auto r = RunVsl({"evaluate", "--config", kDefault, "--set", "observation.latency_s=180", "--set",
                   "observation.predictor=\"" + P("p.pt") + "\"", "--baseline", "constant:0.25",
                   "--episodes", "1", "--set", "episode.duration_s=600", "--out", P("e.h5"),
                   "--no-figures"});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("controller=constant:0.25 "));
  // The predictor undoes a 180 s latency; any other latency is refused.
  r = RunVsl({"evaluate", "--config", kDefault, "--set", "observation.latency_s=120", "--set",
              "observation.predictor=\"" + P("p.pt") + "\"", "--episodes", "1", "--out", P("e2.h5"),
              "--no-figures"});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("observation.latency_s"));
}

TEST_F(TseCliTest, PlanWithThePredictor) {
  // Six one-minute snapshots on 0..12 km, a jam on 6-8 km.
  const double t0 = 1700000000.0;
  std::ostringstream csv;
  csv << "time_s,position_m,speed_mps\n";
  for (int k = 0; k < 6; ++k)
    for (int x = 0; x <= 12000; x += 400)
      csv << static_cast<long>(t0 + 60 * k) << "," << x << "," << (x >= 6000 && x <= 8000 ? 6 : 27)
          << "\n";
  std::ofstream(P("tse.csv")) << csv.str();
  ASSERT_EQ(RunVsl({"plan", "--write-demo-policy", P("policy.pt")}).code, 0);
  const std::string now = std::to_string(static_cast<long>(t0 + 300));
  auto r = RunVsl({"plan", "--policy", P("policy.pt"), "--tse", P("tse.csv"), "--config", kPlanner,
                   "--out", P("plan.json"), "--now", now, "--tse-predictor", P("p.pt")});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("TSE predictor"));
  EXPECT_TRUE(fs::exists(P("plan.json")));
  r = RunVsl({"plan", "--policy", P("policy.pt"), "--tse", P("tse.csv"), "--config", kPlanner,
              "--out", P("plan2.json"), "--now", now, "--tse-predictor", P("policy.pt")});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_FALSE(fs::exists(P("plan2.json")));
}

}  // namespace
}  // namespace vsl
