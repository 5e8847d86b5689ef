#include "src/microsim/target_figure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "src/io/plot.h"

namespace vsl::microsim {

ApproachSeries TargetsAtApproach(const TargetLog& log, const std::vector<double>& offsets_m) {
  ApproachSeries s;
  s.offsets_m = offsets_m;
  s.target_mps.assign(offsets_m.size(), {});
  const std::size_t n = log.updates(), g = log.grid_m.size();
  if (n == 0) return s;
  if (g == 0 || log.target_mps.size() != n * g || log.buffer_speed_mps.size() != n ||
      log.bottleneck_m.size() != n)
    throw std::invalid_argument("TargetsAtApproach: the target log's sizes disagree");
  s.bottleneck_m = log.grid_m.back();
  for (std::size_t k = n; k-- > 0;)
    if (std::isfinite(log.bottleneck_m[k])) {
      s.bottleneck_m = log.bottleneck_m[k];
      break;
    }
  s.t_s = log.t_s;
  for (std::size_t i = 0; i < offsets_m.size(); ++i) {
    const double x = s.bottleneck_m - offsets_m[i];
    // The grid interval holding x (constant outside the grid), as TargetProfile::SpeedAt.
    const std::size_t j = static_cast<std::size_t>(
        std::upper_bound(log.grid_m.begin(), log.grid_m.end(), x) - log.grid_m.begin());
    for (std::size_t k = 0; k < n; ++k) {
      const double* row = log.target_mps.data() + k * g;
      double v;
      if (j == 0)
        v = row[0];
      else if (j >= g)
        v = row[g - 1];
      else
        v = row[j - 1] +
            (x - log.grid_m[j - 1]) / (log.grid_m[j] - log.grid_m[j - 1]) * (row[j] - row[j - 1]);
      s.target_mps[i].push_back(v);
    }
  }
  for (std::size_t k = 0; k < n; ++k) {
    const double u = log.buffer_speed_mps[k];
    s.buffer_mps.push_back(std::isfinite(u) ? u : 0.0);
    if (std::isfinite(u)) ++s.buffer_updates;
  }
  return s;
}

void WriteTargetFigure(const std::string& path, const RunRecord& r) {
  const ApproachSeries s = TargetsAtApproach(r.targets, {2000.0, 1000.0, 500.0});
  if (s.t_s.empty()) return;
  std::vector<double> t_min;
  for (double t : s.t_s) t_min.push_back(t / 60.0);
  std::vector<io::LineSeries> series;
  char label[128];
  for (std::size_t i = 0; i < s.offsets_m.size(); ++i) {
    std::snprintf(label, sizeof label, "target at %.0f m (%.0f m before the bottleneck)",
                  s.bottleneck_m - s.offsets_m[i], s.offsets_m[i]);
    series.push_back({label, t_min, s.target_mps[i]});
  }
  series.push_back({"buffer speed u_b (0: no buffer)", t_min, s.buffer_mps});
  io::LinePlotOptions o;
  char title[256];
  std::snprintf(title, sizeof title, "%s, seed %lld: buffer on in %d of %zu plan updates",
                r.controller.c_str(), static_cast<long long>(r.seed), s.buffer_updates,
                s.t_s.size());
  o.title = title;
  o.x_label = "time (min)";
  o.y_label = "speed (m/s)";
  o.width_px = 1100;
  io::WriteLinePlotPng(path, o, series);
}

}  // namespace vsl::microsim
