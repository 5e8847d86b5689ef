// Loader of the exported TSE frontier predictor (agents/tse/export.h fixes the file
// contract) and its use on the planner's TSE history. This header stays free of LibTorch.
//
// Contract checks of TorchFrontierModel::Load (each failure is a vsl::InputError naming the
// file and the attribute, exit 2):
//   - the archive loads (torch::jit::load) and has a forward method;
//   - format_version is an int equal to kTsePredictorFormatVersion;
//   - segment_position_m is a 1-D tensor of >= 2 finite, strictly increasing positions;
//   - history_steps an int >= 1; step_s, horizon_s, threshold, congested_speed_mps,
//     min_speed_drop_mps finite floats with their ranges (tse::PredictorContract::Validate);
//   - fill_max_match_distance_m, fill_new_frontier_speed_mps (float), fill_vanish ("hold" |
//     "dissolve"): optional (defaults of tse::FillOptions), validated when present;
//   - probe: forward(speed[2, H, S], time_of_day_s[2]) with uniform 0 and 30 m/s must succeed
//     and return a [2, S] tensor of finite values in [0, 1].
#ifndef VSL_SRC_PLANNER_FRONTIER_PREDICTOR_H_
#define VSL_SRC_PLANNER_FRONTIER_PREDICTOR_H_

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "src/planner/tse_io.h"
#include "src/tse/predictor.h"
#include "src/tse/speed_filling.h"

namespace vsl::planner {

inline constexpr int kTsePredictorFormatVersion = 1;

class TorchFrontierModel : public tse::FrontierModel {
 public:
  static std::unique_ptr<TorchFrontierModel> Load(const std::string& path);
  ~TorchFrontierModel() override;
  const tse::PredictorContract& contract() const override { return contract_; }
  void Probabilities(const float* speed, const double* time_of_day_s, std::size_t batch,
                     float* out) override;
  std::string Describe() const override;
  // The speed-filling options stored in the file (defaults where absent).
  const tse::FillOptions& fill() const { return fill_; }
  const std::string& path() const { return path_; }

 private:
  struct Impl;
  TorchFrontierModel();
  std::unique_ptr<Impl> impl_;
  std::string path_, created_by_;
  tse::PredictorContract contract_;
  tse::FillOptions fill_;
};

// The paper's prediction module from an exported file: the model, thresholded, then speed
// filling with the file's fill options. Sets LibTorch to one intra-op thread (the model is
// small and queried once per update).
std::shared_ptr<tse::FramePredictor> LoadTsePredictor(const std::string& path);
// An env config's observation.predictor (`vsl evaluate`, the Python VecEnv): null for
// "none", else LoadTsePredictor(predictor), its errors re-thrown as vsl::InputError
// "<config_name>: key 'observation.predictor': <error>".
std::shared_ptr<tse::FramePredictor> LoadObservationPredictor(const std::string& predictor,
                                                              const std::string& config_name);

// Forecast of the latest snapshot of a TSE history (oldest first, times strictly
// increasing): the input row for the window's time t_k = t_latest - (H - 1 - k) step_s is
// the latest snapshot with time <= t_k + step_s / 2 (the oldest one when none: a short
// history is padded, as the environment pads the start of an episode), each interpolated
// onto the predictor's segment_position_m (design::SpeedProfile: linear, constant outside).
// The predictor's positions must lie within the latest snapshot's extent (else vsl::
// InputError naming `what`). time of day = (time_s + utc_offset_s) mod 86400. The result
// keeps the latest snapshot's positions, time and source; speeds at positions inside the
// predictor's extent are the forecast (interpolated), the others are kept.
TseSnapshot PredictSnapshot(const tse::SpeedPredictor& p, const std::vector<TseSnapshot>& history,
                            double utc_offset_s, const std::string& what);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_FRONTIER_PREDICTOR_H_
