#include "src/tse/frontier_tracking.h"

#include <algorithm>
#include <cmath>

#include "src/util/input_error.h"

namespace vsl::tse {

std::vector<double> SegmentEdges(const double* x, std::size_t n) {
  if (n < 2) throw InputError("tse: at least 2 segments are needed");
  std::vector<double> e(n + 1);
  e[0] = x[0] - 0.5 * (x[1] - x[0]);
  for (std::size_t j = 1; j < n; ++j) e[j] = 0.5 * (x[j - 1] + x[j]);
  e[n] = x[n - 1] + 0.5 * (x[n - 1] - x[n - 2]);
  return e;
}

std::vector<double> FrontierPositions(const uint8_t* flags, const double* x, std::size_t n) {
  const std::vector<double> e = SegmentEdges(x, n);
  std::vector<double> p;
  for (std::size_t j = 0; j + 1 < n; ++j)
    if (flags[j]) p.push_back(e[j + 1]);
  return p;
}

std::vector<uint8_t> FlagsFromPositions(const std::vector<double>& positions, const double* x,
                                        std::size_t n) {
  const std::vector<double> e = SegmentEdges(x, n);
  std::vector<uint8_t> flags(n, 0);
  for (double p : positions) {
    if (!std::isfinite(p)) continue;
    // Frontier j sits on e_{j+1}, j in [0, n-2]: interior edges e_1..e_{n-1}.
    if (p < e[1] - 0.5 * (e[1] - e[0]) || p > e[n - 1] + 0.5 * (e[n] - e[n - 1])) continue;
    std::size_t best = 0;
    double bd = std::abs(p - e[1]);
    for (std::size_t j = 1; j + 1 < n; ++j) {
      const double dd = std::abs(p - e[j + 1]);
      if (dd < bd) {
        bd = dd;
        best = j;
      }
    }
    flags[best] = 1;
  }
  return flags;
}

std::vector<double> ExtrapolateFrontiers(const design::FrontierOptions& opts, const double* window,
                                         std::size_t h, const double* x, std::size_t n,
                                         double step_s, double horizon_s) {
  design::FrontierOptions o = opts;
  o.persistence_updates = static_cast<int>(std::max<std::size_t>(2, h));
  std::vector<design::FrontierSnapshot> history(h);
  for (std::size_t k = 0; k < h; ++k) {
    history[k].time_s = static_cast<double>(k) * step_s;
    design::FindFrontiers(o, x, window + k * n, n, &history[k].frontiers);
  }
  const design::BottleneckReport rep = design::ClassifyFrontiers(o, history);
  std::vector<double> out;
  out.reserve(rep.frontiers.size());
  for (const design::TrackedFrontier& f : rep.frontiers)
    out.push_back(f.position_m + f.speed_mps * horizon_s);
  return out;
}

}  // namespace vsl::tse
