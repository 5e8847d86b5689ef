// Edie's generalized traffic definitions (L. C. Edie, "Discussion of traffic stream
// measurements and definitions", Proc. 2nd Int. Symp. on the Theory of Traffic Flow, 1963):
// for a space-time cell A of area |A| = dx dt,
//   flow     q = (total distance travelled by all vehicles inside A) / |A|   (veh/s)
//   density  k = (total time spent by all vehicles inside A) / |A|           (veh/m)
//   speed    v = q / k = distance / time (space-mean speed)                   (m/s)
// The AV share of a cell is the AVs' part of the time spent in it (so a cell's AV share is
// the AV fraction of its density).
//
// Trajectories are fed as samples: one call per vehicle and simulation step with the
// distance and time of that step, binned by a representative (t, x) of the step.
#ifndef VSL_SRC_MICROSIM_EDIE_H_
#define VSL_SRC_MICROSIM_EDIE_H_

#include <cstddef>
#include <vector>

namespace vsl::microsim {

class EdieGrid {
 public:
  EdieGrid() = default;
  // Cells [x0 + i dx, x0 + (i+1) dx) x [t0 + j dt, t0 + (j+1) dt); the last cell of each
  // axis is shorter when the range is not a multiple of the step (its area is its own).
  // Requires x1 > x0, t1 > t0, dx > 0, dt > 0 (std::invalid_argument otherwise).
  EdieGrid(double x0, double x1, double dx, double t0, double t1, double dt);

  // Adds one trajectory piece: `distance_m` travelled and `time_s` spent in the cell that
  // holds (t, x). Samples outside the grid are ignored.
  void Add(double t, double x, double distance_m, double time_s, bool is_av);

  std::size_t cells_x() const { return nx_; }
  std::size_t cells_t() const { return nt_; }
  // Cell centres and extents.
  std::vector<double> XCentres() const;
  std::vector<double> TCentres() const;
  double CellArea(std::size_t it, std::size_t ix) const;

  // Row-major (t, x) fields, t the slow index: nt * nx values.
  std::vector<double> Flow() const;     // q (veh/s)
  std::vector<double> Density() const;  // k (veh/m)
  std::vector<double> Speed() const;    // v = q / k (m/s); NaN where no vehicle was
  std::vector<double> AvShare() const;  // AV time / time; NaN where no vehicle was

  // Raw sums of one cell (tests, segment speeds).
  double Distance(std::size_t it, std::size_t ix) const { return dist_[it * nx_ + ix]; }
  double Time(std::size_t it, std::size_t ix) const { return time_[it * nx_ + ix]; }

 private:
  double x0_ = 0.0, x1_ = 1.0, dx_ = 1.0, t0_ = 0.0, t1_ = 1.0, dt_ = 1.0;
  std::size_t nx_ = 0, nt_ = 0;
  std::vector<double> dist_, time_, av_time_;
};

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_EDIE_H_
