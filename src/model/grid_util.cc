#include "src/model/grid_util.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace vsl::model {

std::vector<double> SegmentEdges(double length, double step) {
  std::vector<double> e;
  for (int64_t k = 0;; ++k) {
    const double x = static_cast<double>(k) * step;
    if (x >= length * (1.0 - 1e-12)) break;
    e.push_back(x);
  }
  e.push_back(length);
  return e;
}

std::vector<double> Centres(const std::vector<double>& edges) {
  std::vector<double> c(edges.size() - 1);
  for (size_t k = 0; k + 1 < edges.size(); ++k) c[k] = 0.5 * (edges[k] + edges[k + 1]);
  return c;
}

std::vector<double> MidpointEdges(const std::vector<double>& x, double length) {
  std::vector<double> e = {0.0};
  for (size_t k = 0; k + 1 < x.size(); ++k) e.push_back(0.5 * (x[k] + x[k + 1]));
  e.push_back(length);
  return e;
}

CellBins MakeCellBins(const std::vector<double>& edges, double dx, int cells) {
  CellBins b;
  b.start.push_back(0);
  for (size_t k = 0; k + 1 < edges.size(); ++k) {
    const double a = edges[k], e = edges[k + 1];
    const int j0 = std::clamp(static_cast<int>(std::floor(a / dx)), 0, cells - 1);
    const int j1 = std::clamp(static_cast<int>(std::ceil(e / dx)), j0 + 1, cells);
    for (int j = j0; j < j1; ++j) {
      const double ov = std::min(e, (j + 1) * dx) - std::max(a, j * dx);
      if (ov <= 1e-12 * dx) continue;
      b.cell.push_back(j);
      b.weight.push_back(ov / (e - a));
    }
    b.start.push_back(static_cast<int>(b.cell.size()));
  }
  return b;
}

}  // namespace vsl::model
