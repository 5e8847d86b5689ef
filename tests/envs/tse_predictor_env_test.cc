// observation.predictor: the env applies an abstract tse::SpeedPredictor (no LibTorch here)
// to its delayed snapshot history.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <mutex>
#include <vector>

#include "envs/traffic_env.h"
#include "src/tse/predictor.h"
#include "tests/envs/test_config.h"

namespace vsl::envs {
namespace {

using testing::LoadEnvConfig;

// An oracle for control-off runs: it "predicts" by returning the input row `pick` of its
// window (pick = H - 1: persistence). Records the times of day it was called with.
class RowPredictor : public tse::SpeedPredictor {
 public:
  RowPredictor(std::vector<double> x, int h, int pick, double horizon)
      : x_(std::move(x)), h_(h), pick_(pick), horizon_(horizon) {}
  const std::vector<double>& segment_positions_m() const override { return x_; }
  int history_steps() const override { return h_; }
  double step_s() const override { return 60.0; }
  double horizon_s() const override { return horizon_; }
  void Predict(const double* const* history, double tod, double* out) const override {
    for (std::size_t j = 0; j < x_.size(); ++j) out[j] = history[pick_][j];
    std::lock_guard<std::mutex> lock(mu_);
    tods_.push_back(tod);
  }
  std::string Describe() const override { return "row predictor"; }
  std::vector<double> tods() const {
    std::lock_guard<std::mutex> lock(mu_);
    return tods_;
  }

 private:
  std::vector<double> x_;
  int h_, pick_;
  double horizon_;
  mutable std::mutex mu_;
  mutable std::vector<double> tods_;
};

std::vector<double> Centres() {
  std::vector<double> x;
  for (int j = 0; j < 25; ++j) x.push_back(200.0 + 400.0 * j);
  return x;
}

TEST(TseInTheLoop, PredictorReadsTheDelayedWindow) {
  // Control off: dynamics do not depend on what is observed. A "predictor" that returns
  // the newest delayed snapshot is persistence (= the latency-only env); one that returns
  // the oldest of its 6-row window lags 5 more intervals.
  const EnvConfig plain = LoadEnvConfig({"observation.latency_s=180"});
  EnvConfig persist = plain, oldest = plain;
  persist.observation.predictor = "row:5";
  persist.observation.predictor_impl = std::make_shared<RowPredictor>(Centres(), 6, 5, 180.0);
  auto rec = std::make_shared<RowPredictor>(Centres(), 6, 0, 180.0);
  oldest.observation.predictor = "row:0";
  oldest.observation.predictor_impl = rec;
  TrafficVecEnv a(plain, 2, 1), b(persist, 2, 2), c(oldest, 2, 1);
  for (TrafficVecEnv* e : {&a, &b, &c}) e->SetControlEnabled(false);
  std::vector<float> oa, ob, oc;
  a.Reset(5, &oa);
  b.Reset(5, &ob);
  c.Reset(5, &oc);
  std::vector<std::vector<double>> seg_a;
  StepResult r;
  for (int k = 0; k < 12; ++k) {
    a.Step({0.2f, 0.2f}, &r);
    b.Step({0.2f, 0.2f}, &r);
    c.Step({0.2f, 0.2f}, &r);
    EXPECT_EQ(a.observed_segment_speeds(1), b.observed_segment_speeds(1)) << k;
    seg_a.push_back(a.observed_segment_speeds(1));
    if (k >= 5) {
      EXPECT_EQ(c.observed_segment_speeds(1), seg_a[k - 5]) << k;
    }
  }
  // Time of day of the newest delayed snapshot: day_start + t - latency (>= 0).
  const std::vector<double> tods = rec->tods();
  ASSERT_FALSE(tods.empty());
  EXPECT_DOUBLE_EQ(tods.back(), 23400.0 + 12 * 60.0 - 180.0);
}

TEST(TseInTheLoop, SaveLoadWithPredictor) {
  EnvConfig cfg = LoadEnvConfig({"observation.latency_s=180", "episode.duration_s=600"});
  cfg.observation.predictor = "row:3";
  cfg.observation.predictor_impl = std::make_shared<RowPredictor>(Centres(), 6, 3, 180.0);
  TrafficVecEnv env(cfg, 2, 1);
  std::vector<float> obs;
  env.Reset(3, &obs);
  StepResult r;
  for (int k = 0; k < 4; ++k) env.Step({0.2f, 0.25f}, &r);
  const std::string state = env.SaveState();
  std::vector<float> a, b;
  for (int k = 0; k < 8; ++k) {
    env.Step({0.2f, 0.25f}, &r);
    a.insert(a.end(), r.obs.begin(), r.obs.end());
  }
  TrafficVecEnv other(cfg, 2, 1);
  other.Reset(77, &obs);
  other.LoadState(state);
  for (int k = 0; k < 8; ++k) {
    other.Step({0.2f, 0.25f}, &r);
    b.insert(b.end(), r.obs.begin(), r.obs.end());
  }
  EXPECT_EQ(a, b);
}

TEST(TseInTheLoop, ContractMismatchNamesTheKey) {
  auto expect_key = [](EnvConfig cfg, const char* key) {
    try {
      TrafficVecEnv env(cfg, 1, 1);
      FAIL() << "no error for " << key;
    } catch (const KeyError& e) {
      EXPECT_EQ(e.key(), key) << e.what();
    }
  };
  EnvConfig cfg = LoadEnvConfig({"observation.latency_s=180"});
  cfg.observation.predictor = "some.pt";  // a path, but nothing loaded it
  expect_key(cfg, "observation.predictor");
  std::vector<double> fewer = Centres();
  fewer.pop_back();
  cfg.observation.predictor_impl = std::make_shared<RowPredictor>(fewer, 6, 5, 180.0);
  expect_key(cfg, "observation.predictor");
  cfg.observation.predictor_impl = std::make_shared<RowPredictor>(Centres(), 6, 5, 120.0);
  expect_key(cfg, "observation.latency_s");
}

}  // namespace
}  // namespace vsl::envs
