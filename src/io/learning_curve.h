// The learning curve of a training run directory (agents/run_dir.h): metrics.csv's
// mean_return against steps (training) and, when the trainer wrote them, eval.csv's
// evaluation returns (mean_return, else eval_return) against steps; `vsl evaluate` plots it.
#ifndef VSL_SRC_IO_LEARNING_CURVE_H_
#define VSL_SRC_IO_LEARNING_CURVE_H_

#include <string>
#include <vector>

#include "src/io/plot.h"

namespace vsl::io {

// The series found in run_dir (training first, then evaluation), empty ones left out; a
// missing file or column gives no series. Cells that do not parse read as 0 (strtod), a
// short row's missing cells as NaN (training) or skip the row (evaluation).
std::vector<LineSeries> ReadLearningCurve(const std::string& run_dir);

// Plots ReadLearningCurve(run_dir) to out_png; false (nothing written) when it is empty.
bool WriteLearningCurvePng(const std::string& run_dir, const std::string& out_png);

}  // namespace vsl::io

#endif  // VSL_SRC_IO_LEARNING_CURVE_H_
