// The plan's target at the bottleneck's approach over a run (issue 26: "target speed against
// time at the bottleneck's approach, showing when the buffer was on"), from the run's
// TargetLog (output.h), and its PNG (<prefix>.target.png beside the run's other figures).
#ifndef VSL_SRC_MICROSIM_TARGET_FIGURE_H_
#define VSL_SRC_MICROSIM_TARGET_FIGURE_H_

#include <string>
#include <vector>

#include "src/microsim/output.h"

namespace vsl::microsim {

struct ApproachSeries {
  double bottleneck_m = 0.0;                    // the last site logged (the grid's end if none was)
  std::vector<double> offsets_m;                // upstream of the bottleneck
  std::vector<double> t_s;                      // plan updates
  std::vector<std::vector<double>> target_mps;  // [offset][update], linear in the grid
  std::vector<double> buffer_mps;               // u_b while a buffer is laid, else 0
  int buffer_updates = 0;                       // updates with a buffer
};

// The target at bottleneck_m - offset for every update of `log` (an empty log gives empty
// series). std::invalid_argument when the log's sizes disagree.
ApproachSeries TargetsAtApproach(const TargetLog& log, const std::vector<double>& offsets_m);

// Line plot of TargetsAtApproach(r.targets, {2000, 1000, 500}) against time (min); nothing is
// written for a run without plan updates (none).
void WriteTargetFigure(const std::string& path, const RunRecord& r);

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_TARGET_FIGURE_H_
