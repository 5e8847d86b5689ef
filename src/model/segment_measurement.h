// The INRIX-like segment measurement of a PDE state (paper, eq. E:inrix_seg), written once
// for the RL env (envs/traffic_env.cc) and the TSE day simulator (src/tse/day_simulator.cc),
// which used to carry drifted copies (issue 28 item 5: the env clipped noisy speeds to
// [0, vmax], the day simulator only at 0).
//
// Segment k averages the cells of bins (model::MakeCellBins, length weights):
//   space mean: v_k = sum w q_j / sum w rho_j (q = rho V(rho)), an empty segment (sum w rho
//               <= 1e-12) reads its free-flow speed sum w gamma_j;
//   cell mean:  v_k = sum w V(rho_j).
// Noise, one rule: v_k + noise_std_mps N(0, 1) (util/random.h StandardNormal, one draw
// per segment in segment order, only when noise_std_mps > 0), clipped to [0, max_speed_mps]
// (what the planner accepts as a speed reading, planner.max_speed_mps).
#ifndef VSL_SRC_MODEL_SEGMENT_MEASUREMENT_H_
#define VSL_SRC_MODEL_SEGMENT_MEASUREMENT_H_

#include <random>

#include "src/model/grid_util.h"
#include "src/model/road.h"

namespace vsl::model {

struct SegmentMeasurement {
  bool space_mean = true;
  double noise_std_mps = 0.0;  // >= 0
  double max_speed_mps = 60.0;
};

// Writes bins.bins() segment speeds (m/s) of (m, d) into out; draws from rng only when
// opts.noise_std_mps > 0.
void MeasureSegments(const RoadModel& m, const RoadData& d, const CellBins& bins,
                     const SegmentMeasurement& opts, std::mt19937_64& rng, double* out);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_SEGMENT_MEASUREMENT_H_
