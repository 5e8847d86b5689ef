// Held-out evaluation of frontier predictors (paper, "Model Evaluation and Validation": "Key
// metrics include precision, recall, and the F1 score"), plus the MAE of the filled speed
// profile against the true profile horizon_s ahead.
//
// Frontier scores are micro-averaged over every (sample, segment) of the dataset: a true
// positive is a segment flagged both in the prediction and in the label (exact segment);
// precision = TP / (TP + FP), recall = TP / (TP + FN), F1 their harmonic mean (0 when
// undefined). "moved" restricts the count to samples whose label differs from the newest
// input's own frontier vector (where persistence is wrong by construction); the speed MAE
// is the mean |v_pred - v_true| over every (sample, segment), m/s. "oracle_frontiers" fills
// the speeds from the true future frontier vector: the bound of what speed filling can
// reach with a perfect frontier predictor (its F1 is 1 by construction).
#ifndef VSL_SRC_TSE_EVALUATION_H_
#define VSL_SRC_TSE_EVALUATION_H_

#include <cstdint>
#include <string>
#include <vector>

#include "src/tse/dataset.h"
#include "src/tse/predictor.h"
#include "src/tse/speed_filling.h"

namespace vsl::tse {

struct FrontierScore {
  int64_t tp = 0, fp = 0, fn = 0;
  void Add(const uint8_t* pred, const uint8_t* truth, std::size_t n);
  double precision() const;
  double recall() const;
  double f1() const;
};

struct MethodScore {
  std::string method;
  FrontierScore all;
  FrontierScore moved;  // samples whose frontier vector changes over the horizon
  double speed_mae_mps = 0.0;
  int64_t samples = 0;
};

// One line "method=... precision=... recall=... f1=... f1_moved=... speed_mae_mps=...".
std::string FormatMethodScore(const MethodScore& s);

// Scores persistence, constant velocity, oracle frontiers and (when model != nullptr, last)
// the model on every
// sample of d. The model's contract must match the dataset's positions, H and step (vsl::
// InputError otherwise, naming the mismatching field). Batches of `batch` windows.
std::vector<MethodScore> EvaluatePredictors(const TseDataset& d, FrontierModel* model,
                                            const FillOptions& fill, int batch = 256);

}  // namespace vsl::tse

#endif  // VSL_SRC_TSE_EVALUATION_H_
