#include "src/tse/evaluation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "src/tse/frontier_tracking.h"
#include "src/util/input_error.h"

namespace vsl::tse {

void FrontierScore::Add(const uint8_t* pred, const uint8_t* truth, std::size_t n) {
  for (std::size_t j = 0; j < n; ++j) {
    if (pred[j] && truth[j]) ++tp;
    if (pred[j] && !truth[j]) ++fp;
    if (!pred[j] && truth[j]) ++fn;
  }
}
double FrontierScore::precision() const {
  return tp + fp > 0 ? static_cast<double>(tp) / static_cast<double>(tp + fp) : 0.0;
}
double FrontierScore::recall() const {
  return tp + fn > 0 ? static_cast<double>(tp) / static_cast<double>(tp + fn) : 0.0;
}
double FrontierScore::f1() const {
  const double p = precision(), r = recall();
  return p + r > 0.0 ? 2.0 * p * r / (p + r) : 0.0;
}

std::string FormatMethodScore(const MethodScore& s) {
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "method=%s samples=%lld precision=%.4f recall=%.4f f1=%.4f tp=%lld fp=%lld "
                "fn=%lld precision_moved=%.4f recall_moved=%.4f f1_moved=%.4f "
                "speed_mae_mps=%.4f",
                s.method.c_str(), static_cast<long long>(s.samples), s.all.precision(),
                s.all.recall(), s.all.f1(), static_cast<long long>(s.all.tp),
                static_cast<long long>(s.all.fp), static_cast<long long>(s.all.fn),
                s.moved.precision(), s.moved.recall(), s.moved.f1(), s.speed_mae_mps);
  return buf;
}

std::vector<MethodScore> EvaluatePredictors(const TseDataset& d, FrontierModel* model,
                                            const FillOptions& fill, int batch) {
  const std::size_t n = d.segments(), h = static_cast<std::size_t>(d.history_steps);
  const std::size_t ns = d.samples();
  if (model) {
    const PredictorContract& c = model->contract();
    const std::string what = model->Describe();
    if (c.segment_position_m.size() != n)
      throw InputError(what + ": segment_position_m has " +
                       std::to_string(c.segment_position_m.size()) +
                       " segments, the dataset has " + std::to_string(n));
    for (std::size_t j = 0; j < n; ++j)
      if (std::abs(c.segment_position_m[j] - d.segment_position_m[j]) > 1e-6)
        throw InputError(what + ": segment_position_m[" + std::to_string(j) + "] = " +
                         FormatValue(c.segment_position_m[j]) + " m differs from the dataset's " +
                         FormatValue(d.segment_position_m[j]) + " m");
    if (c.history_steps != d.history_steps)
      throw InputError(what + ": history_steps " + std::to_string(c.history_steps) +
                       " differs from the dataset's " + std::to_string(d.history_steps));
    if (std::abs(c.step_s - d.step_s) > 1e-9 || std::abs(c.horizon_s - d.horizon_s) > 1e-9)
      throw InputError(what + ": step_s / horizon_s differ from the dataset's (" +
                       FormatValue(d.step_s) + " / " + FormatValue(d.horizon_s) + " s)");
  }
  const design::FrontierOptions fo = d.frontier_options();
  const double* x = d.segment_position_m.data();
  std::vector<MethodScore> out(model ? 4 : 3);
  out[0].method = "persistence";
  out[1].method = "constant_velocity";
  out[2].method = "oracle_frontiers";
  if (model) out[3].method = "predictor";
  std::vector<double> abs_sum(out.size(), 0.0);
  std::vector<double> window(h * n), filled(n);
  std::vector<float> prob;
  for (std::size_t b0 = 0; b0 < ns; b0 += static_cast<std::size_t>(batch)) {
    const std::size_t bn = std::min<std::size_t>(static_cast<std::size_t>(batch), ns - b0);
    if (model) {
      prob.resize(bn * n);
      model->Probabilities(d.window(b0), d.time_of_day_s.data() + b0, bn, prob.data());
    }
    for (std::size_t b = 0; b < bn; ++b) {
      const std::size_t s = b0 + b;
      const float* win = d.window(s);
      for (std::size_t i = 0; i < h * n; ++i) window[i] = win[i];
      const double* newest = window.data() + (h - 1) * n;
      const uint8_t* truth = d.frontier.data() + s * n;
      const float* vt = d.target_speed_mps.data() + s * n;
      const std::vector<uint8_t> now = FrontierVector(fo, x, newest, n);
      const bool moved = !std::equal(now.begin(), now.end(), truth);
      for (std::size_t m = 0; m < out.size(); ++m) {
        std::vector<uint8_t> flags;
        if (m == 0) {
          flags = now;
          std::copy(newest, newest + n, filled.begin());
        } else {
          if (m == 1) {
            flags = ConstantVelocityFlags(fo, window.data(), h, x, n, d.step_s, d.horizon_s);
          } else if (m == 2) {
            flags.assign(truth, truth + n);
          } else {
            flags.assign(n, 0);
            for (std::size_t j = 0; j + 1 < n; ++j)
              flags[j] = prob[b * n + j] > model->contract().threshold ? 1 : 0;
          }
          FillPredictedSpeeds(fo, fill, x, newest, flags.data(), n, filled.data());
        }
        out[m].all.Add(flags.data(), truth, n);
        if (moved) out[m].moved.Add(flags.data(), truth, n);
        for (std::size_t j = 0; j < n; ++j) abs_sum[m] += std::abs(filled[j] - vt[j]);
        ++out[m].samples;
      }
    }
  }
  for (std::size_t m = 0; m < out.size(); ++m)
    out[m].speed_mae_mps = ns > 0 ? abs_sum[m] / static_cast<double>(ns * n) : 0.0;
  return out;
}

}  // namespace vsl::tse
