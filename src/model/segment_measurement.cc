// The segment measurement (segment_measurement.h).
#include "src/model/segment_measurement.h"

#include <algorithm>

#include "src/model/flux.h"
#include "src/util/random.h"

namespace vsl::model {

void MeasureSegments(const RoadModel& m, const RoadData& d, const CellBins& bins,
                     const SegmentMeasurement& opts, std::mt19937_64& rng, double* out) {
  const int ns = bins.bins();
  for (int k = 0; k < ns; ++k) {
    double sq = 0.0, sr = 0.0, sv = 0.0, sg = 0.0;
    for (int p = bins.start[k]; p < bins.start[k + 1]; ++p) {
      const int j = bins.cell[p];
      const double w = bins.weight[p];
      const double v = Speed(d.gamma[j], m.rho_max, d.rho[j]);
      sq += w * d.rho[j] * v;
      sr += w * d.rho[j];
      sv += w * v;
      sg += w * d.gamma[j];
    }
    double v = opts.space_mean ? (sr > 1e-12 ? sq / sr : sg) : sv;
    if (opts.noise_std_mps > 0.0)
      v = std::clamp(v + opts.noise_std_mps * StandardNormal(rng), 0.0, opts.max_speed_mps);
    out[k] = v;
  }
}

}  // namespace vsl::model
