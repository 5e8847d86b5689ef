// Measurement grids over a road of cells: INRIX-like segments, planner-grid bins. Shared
// by the RL environment (envs/traffic_env.cc) and the TSE day simulator
// (src/tse/day_simulator.cc), so that both measure the same way.
#ifndef VSL_SRC_MODEL_GRID_UTIL_H_
#define VSL_SRC_MODEL_GRID_UTIL_H_

#include <vector>

namespace vsl::model {

// Bin edges 0, step, 2 step, ..., length (the last bin may be shorter).
std::vector<double> SegmentEdges(double length, double step);
// Midpoints of consecutive edges.
std::vector<double> Centres(const std::vector<double>& edges);
// Edges of the bins around points x_0 < ... < x_{n-1} inside [0, length]: 0, the midpoints
// (x_k + x_{k+1}) / 2, length (the cell of each point, for averaging onto a point grid).
std::vector<double> MidpointEdges(const std::vector<double>& x, double length);

// Overlap weights of bins [a_k, b_k) over cells of width dx (CSR): bin k covers
// cell[start[k] .. start[k+1]) with weight overlap / bin length (each bin's weights sum to 1).
struct CellBins {
  std::vector<int> start;  // size bins + 1, into cell / weight
  std::vector<int> cell;
  std::vector<double> weight;
  int bins() const { return static_cast<int>(start.size()) - 1; }
  // sum_j w_j f[cell_j] for bin k: the bin average of a cell field.
  double Average(int k, const double* f) const {
    double s = 0.0;
    for (int p = start[k]; p < start[k + 1]; ++p) s += weight[p] * f[cell[p]];
    return s;
  }
};
CellBins MakeCellBins(const std::vector<double>& edges, double dx, int cells);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_GRID_UTIL_H_
