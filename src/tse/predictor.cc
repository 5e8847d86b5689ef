#include "src/tse/predictor.h"

#include <cmath>
#include <sstream>

#include "src/tse/dataset.h"
#include "src/tse/frontier_tracking.h"
#include "src/util/input_error.h"

namespace vsl::tse {
namespace {

[[noreturn]] void Bad(const std::string& what, const std::string& field, const std::string& msg) {
  throw InputError(what + ": " + field + " " + msg);
}

// Row-major copy of a history given as row pointers.
std::vector<double> Window(const double* const* history, std::size_t h, std::size_t n) {
  std::vector<double> w(h * n);
  for (std::size_t k = 0; k < h; ++k)
    for (std::size_t j = 0; j < n; ++j) w[k * n + j] = history[k][j];
  return w;
}

}  // namespace

design::FrontierOptions PredictorContract::frontier_options() const {
  design::FrontierOptions o;
  o.congested_speed_mps = congested_speed_mps;
  o.min_speed_drop_mps = min_speed_drop_mps;
  return o;
}

void PredictorContract::Validate(const std::string& what) const {
  const std::size_t s = segment_position_m.size();
  if (s < 2) Bad(what, "segment_position_m", "must hold at least 2 segment centres");
  for (std::size_t j = 0; j < s; ++j)
    if (!std::isfinite(segment_position_m[j]) ||
        (j > 0 && !(segment_position_m[j] > segment_position_m[j - 1])))
      Bad(what, "segment_position_m",
          "must be finite and strictly increasing, entry " + std::to_string(j) + " = " +
              FormatValue(segment_position_m[j]));
  if (history_steps < 1 || history_steps > 1000) Bad(what, "history_steps", "must be in [1, 1000]");
  if (!(std::isfinite(step_s) && step_s > 0.0)) Bad(what, "step_s", "must be finite and > 0");
  if (!(std::isfinite(horizon_s) && horizon_s > 0.0))
    Bad(what, "horizon_s", "must be finite and > 0");
  if (!(std::isfinite(threshold) && threshold > 0.0 && threshold < 1.0))
    Bad(what, "threshold", "must lie in (0, 1), got " + FormatValue(threshold));
  if (!(std::isfinite(congested_speed_mps) && congested_speed_mps > 0.0))
    Bad(what, "congested_speed_mps", "must be finite and > 0");
  if (!(std::isfinite(min_speed_drop_mps) && min_speed_drop_mps > 0.0))
    Bad(what, "min_speed_drop_mps", "must be finite and > 0");
}

std::vector<uint8_t> PersistenceFlags(const design::FrontierOptions& fo, const double* window,
                                      std::size_t h, const double* x, std::size_t n) {
  return FrontierVector(fo, x, window + (h - 1) * n, n);
}

std::vector<uint8_t> ConstantVelocityFlags(const design::FrontierOptions& fo, const double* window,
                                           std::size_t h, const double* x, std::size_t n,
                                           double step_s, double horizon_s) {
  return FlagsFromPositions(ExtrapolateFrontiers(fo, window, h, x, n, step_s, horizon_s), x, n);
}

FramePredictor::FramePredictor(std::shared_ptr<FrontierModel> model, FillOptions fill)
    : model_(std::move(model)), fill_(fill) {
  if (!model_) throw std::invalid_argument("FramePredictor: no model");
  contract_ = model_->contract();
  contract_.Validate(model_->Describe());
  fill_.Validate();
}

std::vector<uint8_t> FramePredictor::PredictFlags(const double* const* history,
                                                  double time_of_day_s) const {
  const std::size_t n = contract_.segment_position_m.size();
  const std::size_t h = static_cast<std::size_t>(contract_.history_steps);
  std::vector<float> in(h * n), prob(n);
  for (std::size_t k = 0; k < h; ++k)
    for (std::size_t j = 0; j < n; ++j) in[k * n + j] = static_cast<float>(history[k][j]);
  {
    std::lock_guard<std::mutex> lock(mu_);
    model_->Probabilities(in.data(), &time_of_day_s, 1, prob.data());
  }
  std::vector<uint8_t> flags(n, 0);
  for (std::size_t j = 0; j + 1 < n; ++j) flags[j] = prob[j] > contract_.threshold ? 1 : 0;
  return flags;
}

void FramePredictor::Predict(const double* const* history, double time_of_day_s,
                             double* out) const {
  const std::size_t n = contract_.segment_position_m.size();
  const std::size_t h = static_cast<std::size_t>(contract_.history_steps);
  const std::vector<uint8_t> flags = PredictFlags(history, time_of_day_s);
  FillPredictedSpeeds(contract_.frontier_options(), fill_, contract_.segment_position_m.data(),
                      history[h - 1], flags.data(), n, out);
}

std::string FramePredictor::Describe() const {
  std::ostringstream os;
  os << model_->Describe() << " + speed filling (" << contract_.segment_position_m.size()
     << " segments, " << contract_.history_steps << " x " << contract_.step_s
     << " s window, horizon " << contract_.horizon_s << " s)";
  return os.str();
}

void PersistencePredictor::Predict(const double* const* history, double, double* out) const {
  const std::size_t n = c_.segment_position_m.size();
  for (std::size_t j = 0; j < n; ++j) out[j] = history[c_.history_steps - 1][j];
}

void ConstantVelocityPredictor::Predict(const double* const* history, double, double* out) const {
  const std::size_t n = c_.segment_position_m.size();
  const std::size_t h = static_cast<std::size_t>(c_.history_steps);
  const std::vector<double> w = Window(history, h, n);
  const design::FrontierOptions fo = c_.frontier_options();
  const std::vector<uint8_t> flags = ConstantVelocityFlags(
      fo, w.data(), h, c_.segment_position_m.data(), n, c_.step_s, c_.horizon_s);
  FillPredictedSpeeds(fo, fill_, c_.segment_position_m.data(), history[h - 1], flags.data(), n, out);
}

}  // namespace vsl::tse
