// The exported TSE predictor loaded through the planner (contract checks, speed forecast of
// a TSE history).
#include "src/planner/frontier_predictor.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "agents/tse/export.h"
#include "agents/tse/trainer.h"
#include "src/planner/policy.h"
#include "src/tse/dataset.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {
namespace fs = std::filesystem;

constexpr int kSegs = 6;

// A one-epoch predictor on 4 days of a standing jam (segments 0..3 slow).
std::string MakePredictor() {
  static std::string path;
  if (!path.empty()) return path;
  tse::TseDataset ds;
  for (int j = 0; j < kSegs; ++j) ds.segment_position_m.push_back(1200.0 + 400.0 * j);
  ds.history_steps = 2;
  ds.congested_speed_mps = 17.88;
  ds.min_speed_drop_mps = 8.94;
  for (int d = 0; d < 4; ++d) {
    tse::DaySeries day;
    day.day = d;
    day.time_of_day0_s = 25000.0;
    for (int k = 0; k < 8; ++k)
      for (int j = 0; j < kSegs; ++j) day.speed_mps.push_back(j <= 3 ? 6.0 : 28.0);
    tse::AppendDaySamples(day, &ds);
  }
  const fs::path dir = fs::temp_directory_path() / ("vsl_fp_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  agents::TseTrainSetup s;
  s.model.d_model = 8;
  s.model.heads = 2;
  s.model.layers = 1;
  s.model.ffn_dim = 8;
  s.train.epochs = 1;
  s.train.val_fraction = 0.25;
  s.run_dir = dir.string();
  s.progress = false;
  agents::TseTrainer t(s, ds);
  t.Run(false);
  path = (dir / "predictor.pt").string();
  agents::ExportTsePredictor(agents::ResolveTseCheckpoint(dir.string()), path, "test");
  return path;
}

TEST(TorchFrontierModel, LoadsTheContract) {
  const auto m = TorchFrontierModel::Load(MakePredictor());
  EXPECT_EQ(m->contract().segment_position_m.size(), static_cast<size_t>(kSegs));
  EXPECT_EQ(m->contract().history_steps, 2);
  EXPECT_DOUBLE_EQ(m->contract().horizon_s, 180.0);
  EXPECT_DOUBLE_EQ(m->fill().max_match_distance_m, tse::FillOptions{}.max_match_distance_m);
  std::vector<float> in(3 * 2 * kSegs, 20.0f), out(3 * kSegs);
  const double tod[3] = {25000, 26000, 27000};
  m->Probabilities(in.data(), tod, 3, out.data());
  for (float p : out) {
    EXPECT_GE(p, 0.0f);
    EXPECT_LE(p, 1.0f);
  }
}

TEST(TorchFrontierModel, BadFilesNameTheFileAndTheField) {
  const std::string policy = (fs::temp_directory_path() / "vsl_fp_policy.pt").string();
  WriteSyntheticPolicy(policy, {-500.0, 0.0}, 0.05, 0.3);
  try {
    TorchFrontierModel::Load(policy);
    FAIL();
  } catch (const InputError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find(policy), std::string::npos) << w;
    EXPECT_NE(w.find("'segment_position_m'"), std::string::npos) << w;
  }
  const std::string junk = (fs::temp_directory_path() / "vsl_fp_junk.pt").string();
  {
    std::FILE* f = std::fopen(junk.c_str(), "w");
    std::fputs("not a torchscript archive", f);
    std::fclose(f);
  }
  try {
    TorchFrontierModel::Load(junk);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(junk), std::string::npos) << e.what();
  }
  fs::remove(policy);
  fs::remove(junk);
}

TEST(PredictSnapshot, ForecastsTheLatestSnapshotOnItsOwnPositions) {
  const auto p = LoadTsePredictor(MakePredictor());
  // TSE on a finer grid that covers the predictor's [1200, 3200] m.
  std::vector<TseSnapshot> hist;
  for (int k = 0; k < 3; ++k) {
    TseSnapshot s;
    s.time_s = 1700000000.0 + 60.0 * k;
    s.source = "t.csv";
    for (double x = 0.0; x <= 4000.0; x += 200.0) {
      s.position_m.push_back(x);
      s.speed_mps.push_back(x < 2700.0 ? 6.0 : 28.0);
    }
    hist.push_back(s);
  }
  const TseSnapshot out = PredictSnapshot(*p, hist, 0.0, "test");
  ASSERT_EQ(out.position_m, hist.back().position_m);
  EXPECT_DOUBLE_EQ(out.time_s, hist.back().time_s);
  // Outside the predictor's extent the speeds are kept.
  EXPECT_DOUBLE_EQ(out.speed_mps.front(), 6.0);
  EXPECT_DOUBLE_EQ(out.speed_mps.back(), 28.0);
  for (double v : out.speed_mps) {
    EXPECT_GE(v, 0.0);
    EXPECT_LE(v, 28.0 + 1e-9);
  }
  // A TSE that does not cover the predictor's segments is refused.
  std::vector<TseSnapshot> narrow = hist;
  for (auto& s : narrow) {
    s.position_m = {1500.0, 2000.0};
    s.speed_mps = {10.0, 10.0};
  }
  EXPECT_THROW(PredictSnapshot(*p, narrow, 0.0, "test"), InputError);
}

}  // namespace
}  // namespace vsl::planner
