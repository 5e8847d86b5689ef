#include "src/microsim/edie.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace vsl::microsim {
namespace {

// Number of cells of step d covering [a, b): ceil with a tolerance, so that a range that is
// a multiple of the step up to round-off gets no sliver cell.
std::size_t CellCount(double a, double b, double d) {
  const double n = (b - a) / d;
  return static_cast<std::size_t>(std::max(1.0, std::ceil(n - 1e-9)));
}

}  // namespace

EdieGrid::EdieGrid(double x0, double x1, double dx, double t0, double t1, double dt)
    : x0_(x0), x1_(x1), dx_(dx), t0_(t0), t1_(t1), dt_(dt) {
  if (!(x1 > x0) || !(t1 > t0) || !(dx > 0.0) || !(dt > 0.0))
    throw std::invalid_argument("EdieGrid: need x1 > x0, t1 > t0, dx > 0, dt > 0");
  nx_ = CellCount(x0, x1, dx);
  nt_ = CellCount(t0, t1, dt);
  dist_.assign(nx_ * nt_, 0.0);
  time_.assign(nx_ * nt_, 0.0);
  av_time_.assign(nx_ * nt_, 0.0);
}

void EdieGrid::Add(double t, double x, double distance_m, double time_s, bool is_av) {
  if (!(x >= x0_ && x < x1_ && t >= t0_ && t < t1_)) return;
  const std::size_t ix = std::min(nx_ - 1, static_cast<std::size_t>((x - x0_) / dx_));
  const std::size_t it = std::min(nt_ - 1, static_cast<std::size_t>((t - t0_) / dt_));
  const std::size_t k = it * nx_ + ix;
  dist_[k] += distance_m;
  time_[k] += time_s;
  if (is_av) av_time_[k] += time_s;
}

std::vector<double> EdieGrid::XCentres() const {
  std::vector<double> c(nx_);
  for (std::size_t i = 0; i < nx_; ++i)
    c[i] = 0.5 * (x0_ + i * dx_ + std::min(x1_, x0_ + (i + 1) * dx_));
  return c;
}

std::vector<double> EdieGrid::TCentres() const {
  std::vector<double> c(nt_);
  for (std::size_t j = 0; j < nt_; ++j)
    c[j] = 0.5 * (t0_ + j * dt_ + std::min(t1_, t0_ + (j + 1) * dt_));
  return c;
}

double EdieGrid::CellArea(std::size_t it, std::size_t ix) const {
  const double w = std::min(x1_, x0_ + (ix + 1) * dx_) - (x0_ + ix * dx_);
  const double h = std::min(t1_, t0_ + (it + 1) * dt_) - (t0_ + it * dt_);
  return w * h;
}

std::vector<double> EdieGrid::Flow() const {
  std::vector<double> q(dist_.size());
  for (std::size_t it = 0; it < nt_; ++it)
    for (std::size_t ix = 0; ix < nx_; ++ix)
      q[it * nx_ + ix] = dist_[it * nx_ + ix] / CellArea(it, ix);
  return q;
}

std::vector<double> EdieGrid::Density() const {
  std::vector<double> k(time_.size());
  for (std::size_t it = 0; it < nt_; ++it)
    for (std::size_t ix = 0; ix < nx_; ++ix)
      k[it * nx_ + ix] = time_[it * nx_ + ix] / CellArea(it, ix);
  return k;
}

std::vector<double> EdieGrid::Speed() const {
  std::vector<double> v(time_.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t k = 0; k < time_.size(); ++k)
    if (time_[k] > 0.0) v[k] = dist_[k] / time_[k];
  return v;
}

std::vector<double> EdieGrid::AvShare() const {
  std::vector<double> s(time_.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t k = 0; k < time_.size(); ++k)
    if (time_[k] > 0.0) s[k] = av_time_[k] / time_[k];
  return s;
}

}  // namespace vsl::microsim
