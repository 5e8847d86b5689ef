// `vsl evaluate`'s report pieces: the sweep size, the --baseline checks, the comparison lines
// (exact text) and the figures written.
#include "envs/evaluation_report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "envs/env_factory.h"
#include "src/util/input_error.h"
#include "tests/util/error_of.h"

namespace vsl::envs {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using ::vsl::test::ErrorOf;

TEST(EvaluationReport, SweepPointsFromTheCommandLineElseTheConfig) {
  const io::Config none = io::Config::FromString("", "a.toml");
  EXPECT_EQ(ReadSweepPoints(none, 0), 7);
  EXPECT_EQ(ReadSweepPoints(none, 3), 3);
  const io::Config five = io::Config::FromString("[eval]\nsweep_points = 5\n", "b.toml");
  EXPECT_EQ(ReadSweepPoints(five, 0), 5);
  EXPECT_EQ(ReadSweepPoints(five, 4), 4);
  const io::Config one = io::Config::FromString("[eval]\nsweep_points = 1\n", "c.toml");
  EXPECT_THAT(ErrorOf([&] { ReadSweepPoints(one, 0); }), HasSubstr("sweep_points"));
  EXPECT_THAT(ErrorOf([&] { ReadSweepPoints(none, 1); }), HasSubstr("--sweep-points"));
}

TEST(EvaluationReport, TrainSeedFromTheCommandLineElseTrainSeedElseOne) {
  const io::Config none = io::Config::FromString("", "a.toml");
  EXPECT_EQ(ReadTrainSeed(none, std::nullopt), 1u);
  EXPECT_EQ(ReadTrainSeed(none, 9u), 9u);
  const io::Config seven = io::Config::FromString("[train]\nseed = 7\n", "b.toml");
  EXPECT_EQ(ReadTrainSeed(seven, std::nullopt), 7u);
  EXPECT_EQ(ReadTrainSeed(seven, 3u), 3u);
}

TEST(EvaluationReport, BaselinesDefaultAndRefusals) {
  const std::string path = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";
  const io::Config cfg = io::Config::LoadFile(path);
  const EnvConfig env = ParseEnvConfig(cfg.root());
  const auto with = ParseEvalBaselines({}, true, env, 7, path);
  ASSERT_EQ(with.size(), 2u);
  EXPECT_EQ(with[0].name, "none");
  EXPECT_EQ(with[1].kind, control::ControllerKind::kSweep);
  EXPECT_EQ(ParseEvalBaselines({}, false, env, 7, path).size(), 1u);
  EXPECT_THAT(ErrorOf([&] { ParseEvalBaselines({"policy"}, true, env, 7, path); }),
              HasSubstr("--baseline policy: the policy is given by --policy or --checkpoint"));
  EXPECT_THAT(ErrorOf([&] { ParseEvalBaselines({"constant:0.9"}, false, env, 7, path); }),
              HasSubstr("action.rho_b_min_veh_per_m / action.rho_b_max_veh_per_m of " + path));
}

EvalResult Result(const std::string& name, double q, double std_mps) {
  EvalResult r;
  r.controller = name;
  r.throughput_veh_per_h = q;
  r.speed_std_mps = std_mps;
  return r;
}

TEST(EvaluationReport, FiguresOfRecordedEpisodes) {
  const fs::path dir =
      fs::temp_directory_path() / ("vsl_eval_report_" + std::to_string(::getpid())) / "figs";
  EpisodeFields e;
  e.x_m = {50, 150};
  e.t_s = {0, 60};
  e.speed = {30, 20, 25, 10};
  e.target_speed = {NAN, NAN, NAN, NAN};
  EvalResult none = Result("none", 1, 1), constant = Result("constant:0.15", 1, 1);
  none.fields = {e};
  e.target_speed = {NAN, NAN, 20, 20};
  constant.fields = {e};
  const EvalResult unrecorded = Result("mpc", 1, 1);
  EXPECT_EQ(WriteEvaluationFigures({none, constant, unrecorded}, 30.0, dir.string(), "ev", ""), 3);
  EXPECT_TRUE(fs::exists(dir / "ev_none_speed.png"));
  EXPECT_FALSE(fs::exists(dir / "ev_none_target_speed.png"));
  EXPECT_TRUE(fs::exists(dir / "ev_constant_0.15_speed.png"));
  EXPECT_TRUE(fs::exists(dir / "ev_constant_0.15_target_speed.png"));
  fs::remove_all(dir.parent_path());
}

}  // namespace
}  // namespace vsl::envs
