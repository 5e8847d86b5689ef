// Headless evaluation: controller specs, recorded fields, summary lines.
#include "envs/evaluation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "src/control/buffer_policy.h"
#include "src/io/hdf5_io.h"
#include "src/util/input_error.h"
#include "tests/envs/test_config.h"

namespace vsl::envs {
namespace {

using testing::LoadEnvConfig;

control::ControllerSpec Spec(const std::string& text) {
  return control::ParseController(text, "--baseline");
}

TEST(Evaluation, PolicyIsNotABaseline) {
  const EnvConfig cfg = LoadEnvConfig({"episode.duration_s=300"});
  EXPECT_THROW(RunBaseline(cfg, Spec("policy"), 0, 1, 5, 1, false), InputError);
}

TEST(Evaluation, SweepCoversTheActionBounds) {
  const EnvConfig cfg = LoadEnvConfig();
  const auto s = ExpandController(Spec("sweep"), cfg, 5);
  ASSERT_EQ(s.size(), 5u);
  EXPECT_DOUBLE_EQ(s.front().rho_b, cfg.action.rho_b_min_veh_per_m);
  EXPECT_DOUBLE_EQ(s.back().rho_b, cfg.action.rho_b_max_veh_per_m);
  EXPECT_THROW(ExpandController(Spec("sweep"), cfg, 1), InputError);
}

TEST(Evaluation, RecordsFieldsOverTheEpisode) {
  const EnvConfig cfg = LoadEnvConfig({"episode.duration_s=600"});
  const auto r = RunBaseline(cfg, Spec("constant:0.15"), 0, 2, 5, 1, true);
  ASSERT_EQ(r.size(), 1u);
  const EvalResult& e = r[0];
  ASSERT_EQ(e.fields.size(), 2u);
  const EpisodeFields& f = e.fields[0];
  EXPECT_EQ(f.frames(), 11);  // t = 0 and 10 interval ends
  EXPECT_EQ(f.t_s.front(), 0.0);
  EXPECT_EQ(f.t_s.back(), 600.0);
  EXPECT_EQ(f.cells(), cfg.road.cells);
  EXPECT_EQ(f.density.size(), static_cast<size_t>(f.frames() * f.cells()));
  EXPECT_EQ(f.target_speed.size(), f.density.size());
  EXPECT_TRUE(std::isnan(f.target_speed[0]));           // frame 0: no target yet
  EXPECT_FALSE(std::isnan(f.target_speed[f.cells()]));  // frame 1: applied target
  EXPECT_EQ(f.av_position.size(), f.t_s.size() * f.av_ids.size());
  EXPECT_GT(f.av_ids.size(), 0u);
  EXPECT_EQ(e.episodes.size(), 2u);
  EXPECT_GT(e.throughput_veh_per_h, 0.0);
  EXPECT_GT(e.travel_time_h, 0.0);
  const std::string line = FormatEvalLine(e);
  EXPECT_EQ(line.rfind("controller=constant:0.15 throughput_veh_per_h=", 0), 0u) << line;
  EXPECT_NE(line.find(" mean_speed_mps="), std::string::npos);
  EXPECT_NE(line.find(" speed_std_mps="), std::string::npos);
  EXPECT_NE(line.find(" travel_time_h="), std::string::npos);
}

// Each episode keeps its draws (what the controller could not see), the env's own for that
// seed, and the HDF5 file carries them as the episode group's attributes.
TEST(Evaluation, EpisodesKeepTheirDrawsInTheResultAndTheFile) {
  const EnvConfig cfg = LoadEnvConfig(
      {"episode.duration_s=300", "episode.severity_min=0.9", "episode.severity_max=1.1"});
  const auto r = RunBaseline(cfg, Spec("constant:0.2"), 0, 3, 7, 1, true);
  ASSERT_EQ(r.size(), 1u);
  TrafficVecEnv env(cfg, 3, 1);
  std::vector<float> obs;
  env.Reset(7, &obs);
  for (int i = 0; i < 3; ++i) {
    const EpisodeDraw& want = env.episode_draw(i);
    const EpisodeDraw& got = r[0].episodes[i].draw;
    EXPECT_EQ(got.demand_level, want.demand_level) << i;
    EXPECT_EQ(got.demand_shift_s, want.demand_shift_s) << i;
    EXPECT_EQ(got.severity, want.severity) << i;
    EXPECT_EQ(got.initial_density_veh_per_m, want.initial_density_veh_per_m) << i;
    EXPECT_GE(got.severity, 0.9);
    EXPECT_LE(got.severity, 1.1);
  }
  EXPECT_NE(r[0].episodes[0].draw.severity, r[0].episodes[1].draw.severity);
  const std::string path =
      (std::filesystem::temp_directory_path() / "vsl_eval_draws_test.h5").string();
  WriteEvaluationH5(path, r, "", "");
  {
    const io::H5File f = io::H5File::Open(path);
    for (int i = 0; i < 3; ++i) {
      const std::string g = "/constant_0.2/episode_" + std::to_string(i);
      EXPECT_EQ(f.ReadDoubleAttr(g, "severity"), r[0].episodes[i].draw.severity);
      EXPECT_EQ(f.ReadDoubleAttr(g, "demand_level"), r[0].episodes[i].draw.demand_level);
      EXPECT_EQ(f.ReadDoubleAttr(g, "demand_shift_s"), r[0].episodes[i].draw.demand_shift_s);
      EXPECT_EQ(f.ReadDoubleAttr(g, "initial_density_veh_per_m"),
                r[0].episodes[i].draw.initial_density_veh_per_m);
      EXPECT_EQ(f.ReadDoubleAttr(g, "throughput_veh_per_h"), r[0].episodes[i].throughput_veh_per_h);
    }
  }
  std::filesystem::remove(path);
}

TEST(Evaluation, NoneDisablesTargets) {
  const EnvConfig cfg = LoadEnvConfig({"episode.duration_s=300"});
  const auto r = RunBaseline(cfg, Spec("none"), 0, 1, 5, 1, true);
  for (double v : r[0].fields[0].target_speed) EXPECT_TRUE(std::isnan(v));
  for (double v : r[0].fields[0].rho_b) EXPECT_TRUE(std::isnan(v));
}

TEST(Evaluation, MpcBaselineTakesTheTargetsOfTheOptimalPlanner) {
  const EnvConfig cfg = LoadEnvConfig({"episode.duration_s=600"});
  const auto r = RunBaseline(cfg, Spec("mpc"), 0, 1, 5, 1, true);
  ASSERT_EQ(r.size(), 1u);
  const EpisodeFields& f = r[0].fields[0];
  for (double v : f.rho_b) EXPECT_TRUE(std::isnan(v));  // no buffer action
  // Every interval has a target on every cell, within the MPC's speed bounds (or the
  // smoothed profile on a fallback, which is below the road's speed limit).
  for (int k = 1; k < f.frames(); ++k) {
    for (int j = 0; j < f.cells(); ++j) {
      const double v = f.target_speed[static_cast<size_t>(k) * f.cells() + j];
      ASSERT_FALSE(std::isnan(v)) << k << " " << j;
      EXPECT_GE(v, 0.0);
      EXPECT_LE(v, std::max(cfg.pipeline.mpc.v_max_mps, cfg.road.speed_limit_mps) + 1e-9);
    }
  }
  // The same episode with the same seed without control differs: the targets act.
  const auto none = RunBaseline(cfg, Spec("none"), 0, 1, 5, 1, false);
  EXPECT_NE(r[0].travel_time_h, none[0].travel_time_h);
}

TEST(Evaluation, BadMpcKeyNamesIt) {
  try {
    LoadEnvConfig({"mpc.d_max_m=-5"});
    ADD_FAILURE() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("mpc.d_max_m"), std::string::npos) << e.what();
  }
}

TEST(Evaluation, PolicyControllerIsCalledWithObservations) {
  const EnvConfig cfg = LoadEnvConfig({"episode.duration_s=300"});
  int calls = 0;
  Controller ctl = [&](const std::vector<float>& obs, int n, int d, std::vector<float>* a) {
    EXPECT_EQ(obs.size(), static_cast<size_t>(n * d));
    a->assign(n, 0.2f);
    ++calls;
  };
  const EvalResult r = RunEpisodes(cfg, "policy", &ctl, 3, 1, 1, false);
  EXPECT_EQ(calls, 5);
  EXPECT_EQ(r.controller, "policy");
  EXPECT_EQ(r.episodes.size(), 3u);
}

// A policy whose every output is "off" (rho_b_off_above set; Query gives 0).
class OffPolicy : public control::BufferPolicy {
 public:
  const std::vector<double>& obs_positions_m() const override { return offsets_; }
  double rho_b_min() const override { return 0.15; }
  double rho_b_max() const override { return 0.32; }
  std::optional<double> rho_b_off_above() const override { return 0.30; }
  void Query(const float*, std::size_t batch, double* rho_b) override {
    for (std::size_t i = 0; i < batch; ++i) rho_b[i] = 0.0;
  }
  std::string Describe() const override { return "off"; }

 private:
  std::vector<double> offsets_ = {0.0};
};

TEST(Evaluation, PolicyControllerHandsOffToTheEnvAsOff) {
  // "Off" reaches the env as the range's top, which it maps to no buffer, not as 0, which
  // the env would clip to rho_b_min, its tightest buffer.
  OffPolicy p;
  const Controller ctl = PolicyController(&p);
  std::vector<float> a;
  ctl(std::vector<float>(2, 20.0f), 2, 1, &a);
  ASSERT_EQ(a.size(), 2u);
  for (float x : a) EXPECT_EQ(x, 0.32f);
  EXPECT_EQ(control::RhoBOfAction(a[0], p.rho_b_off_above()), 0.0);
}

// Issue 27, a fair baseline: the constant picked on the training seeds is scored on the
// held-out episodes beside the in-sample best (which picks and scores on the same ones).
TEST(Evaluation, SummaryReportsTheInSampleAndTheTrainingSeedPick) {
  auto result = [](const std::string& name, double q) {
    EvalResult r;
    r.controller = name;
    r.throughput_veh_per_h = q;
    r.speed_std_mps = 4.0;
    return r;
  };
  const std::vector<EvalResult> held = {result("none", 5000.0), result("constant:0.2", 5100.0),
                                        result("constant:0.25", 5150.0),
                                        result("constant:off", 5200.0), result("policy", 5175.0)};
  const std::vector<EvalResult> train = {result("constant:0.2", 5300.0),
                                         result("constant:0.25", 5250.0)};
  const EvaluationSummary s = SummarizeEvaluation(held, train, 1, 8);
  ASSERT_NE(s.best_in_sample, nullptr);
  EXPECT_EQ(s.best_in_sample->controller, "constant:0.25");  // "off" is not a candidate
  ASSERT_NE(s.train_pick, nullptr);
  EXPECT_EQ(s.train_pick->controller, "constant:0.2");
  EXPECT_EQ(s.train_pick_train_throughput_veh_per_h, 5300.0);
  const std::vector<std::string> lines = FormatSummaryLines(s);
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0], "# best constant constant:0.25: throughput +3.00% vs none, speed std +0.00%");
  EXPECT_EQ(lines[1],
            "# constant picked on training seeds 1..8 (8 episodes): constant:0.2 (5300 veh/h "
            "there); held out: throughput 5100 veh/h, +2.00% vs none");
  EXPECT_EQ(lines[3],
            "# policy: throughput +3.50% vs none, 100.49% of the best constant, 101.47% of the "
            "constant picked on training seeds");
  const std::string csv = FormatSummaryCsv(held, train, s);
  EXPECT_NE(csv.find("policy,5175,0,4,0,3.5000,100.4854,101.4706,0\n"), std::string::npos) << csv;
  EXPECT_NE(csv.find("train:constant:0.2,5300,,,,,,,1\n"), std::string::npos) << csv;
  // Without a training sweep: the in-sample lines only, as before.
  EXPECT_EQ(FormatSummaryLines(SummarizeEvaluation(held, {}, 1, 8)).size(), 3u);
}

}  // namespace
}  // namespace vsl::envs
