// Interfaces of the prediction module (paper, "TSE Enhancement", "Prediction Module"), free
// of LibTorch so that envs/ and src/planner/ use them alike:
//
//   FrontierModel   window of segment speeds + time of day -> frontier probabilities per
//                   segment (the Transformer; implemented by src/planner/frontier_predictor
//                   for an exported TorchScript file, and by tests without LibTorch);
//   SpeedPredictor  history of segment speeds + time of day -> predicted segment speeds
//                   horizon_s after the newest snapshot (what the environment's observation
//                   path and the planner consume);
//   FramePredictor  the paper's module: a FrontierModel, thresholded, then speed filling
//                   (speed_filling.h) of the newest snapshot;
//   PersistencePredictor, ConstantVelocityPredictor: the two baselines as SpeedPredictors.
//
// Contract (the exported file's attributes, agents/tse/export.h): segment_position_m (the
// segment centres the model was trained on), history_steps H, step_s, horizon_s (the data
// latency it undoes), threshold (probability -> frontier flag), congested_speed_mps and
// min_speed_drop_mps (the PeMS thresholds of its labels; speed filling finds the current
// frontiers with the same ones).
#ifndef VSL_SRC_TSE_PREDICTOR_H_
#define VSL_SRC_TSE_PREDICTOR_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "src/design/bottleneck_identification.h"
#include "src/tse/speed_filling.h"

namespace vsl::tse {

struct PredictorContract {
  std::vector<double> segment_position_m;
  int history_steps = 6;
  double step_s = 60.0;
  double horizon_s = 180.0;
  double threshold = 0.5;
  double congested_speed_mps = 17.88;
  double min_speed_drop_mps = 8.94;
  design::FrontierOptions frontier_options() const;
  // Throws vsl::InputError "<what>: <field> ..." naming the first bad field.
  void Validate(const std::string& what) const;
};

class FrontierModel {
 public:
  virtual ~FrontierModel() = default;
  virtual const PredictorContract& contract() const = 0;
  // speed: batch windows of H x S speeds (m/s, oldest snapshot first, row-major);
  // time_of_day_s: batch (s after midnight of each newest snapshot). Writes batch x S
  // frontier probabilities in [0, 1]. Need not be thread-safe (FramePredictor locks).
  virtual void Probabilities(const float* speed, const double* time_of_day_s, std::size_t batch,
                             float* out) = 0;
  virtual std::string Describe() const = 0;
};

class SpeedPredictor {
 public:
  virtual ~SpeedPredictor() = default;
  virtual const std::vector<double>& segment_positions_m() const = 0;
  virtual int history_steps() const = 0;
  virtual double step_s() const = 0;
  virtual double horizon_s() const = 0;
  // history: history_steps() pointers to segment_positions_m().size() speeds each (m/s),
  // oldest first, step_s apart; time_of_day_s of the newest. Writes the predicted speeds
  // at newest + horizon_s. Thread-safe (the environment calls it from parallel envs).
  virtual void Predict(const double* const* history, double time_of_day_s, double* out) const = 0;
  virtual std::string Describe() const = 0;
};

// The newest snapshot's frontiers as the prediction (persistence baseline).
std::vector<uint8_t> PersistenceFlags(const design::FrontierOptions& fo, const double* window,
                                      std::size_t h, const double* x, std::size_t n);
// Constant-velocity baseline flags (frontier_tracking.h ExtrapolateFrontiers).
std::vector<uint8_t> ConstantVelocityFlags(const design::FrontierOptions& fo, const double* window,
                                           std::size_t h, const double* x, std::size_t n,
                                           double step_s, double horizon_s);

class FramePredictor : public SpeedPredictor {
 public:
  // Validates the model's contract and fill (vsl::InputError).
  FramePredictor(std::shared_ptr<FrontierModel> model, FillOptions fill);
  const std::vector<double>& segment_positions_m() const override {
    return contract_.segment_position_m;
  }
  int history_steps() const override { return contract_.history_steps; }
  double step_s() const override { return contract_.step_s; }
  double horizon_s() const override { return contract_.horizon_s; }
  void Predict(const double* const* history, double time_of_day_s, double* out) const override;
  std::string Describe() const override;
  // The thresholded frontier vector of one window (for reports and tests).
  std::vector<uint8_t> PredictFlags(const double* const* history, double time_of_day_s) const;
  const PredictorContract& contract() const { return contract_; }

 private:
  std::shared_ptr<FrontierModel> model_;
  PredictorContract contract_;
  FillOptions fill_;
  mutable std::mutex mu_;  // FrontierModel is not thread-safe
};

// Baselines with the same contract (threshold unused).
class PersistencePredictor : public SpeedPredictor {
 public:
  explicit PersistencePredictor(PredictorContract c) : c_(std::move(c)) {}
  const std::vector<double>& segment_positions_m() const override { return c_.segment_position_m; }
  int history_steps() const override { return c_.history_steps; }
  double step_s() const override { return c_.step_s; }
  double horizon_s() const override { return c_.horizon_s; }
  void Predict(const double* const* history, double, double* out) const override;
  std::string Describe() const override { return "persistence"; }

 private:
  PredictorContract c_;
};

class ConstantVelocityPredictor : public SpeedPredictor {
 public:
  ConstantVelocityPredictor(PredictorContract c, FillOptions fill)
      : c_(std::move(c)), fill_(fill) {}
  const std::vector<double>& segment_positions_m() const override { return c_.segment_position_m; }
  int history_steps() const override { return c_.history_steps; }
  double step_s() const override { return c_.step_s; }
  double horizon_s() const override { return c_.horizon_s; }
  void Predict(const double* const* history, double, double* out) const override;
  std::string Describe() const override { return "constant_velocity"; }

 private:
  PredictorContract c_;
  FillOptions fill_;
};

}  // namespace vsl::tse

#endif  // VSL_SRC_TSE_PREDICTOR_H_
