#include "src/microsim/idm_equilibrium.h"

#include <cmath>

#include "src/util/input_error.h"

namespace vsl::microsim {

void IdmEquilibrium::Validate(const std::string& prefix) const {
  auto positive = [&](const char* key, double v) {
    if (!(std::isfinite(v) && v > 0.0))
      throw InputError(prefix + "." + key + " = " + FormatValue(v) + ": must be > 0");
  };
  positive("desired_speed_mps", desired_speed_mps);
  positive("time_headway_s", time_headway_s);
  positive("length_m", length_m);
  positive("delta", delta);
  if (!(std::isfinite(min_gap_m) && min_gap_m >= 0.0))
    throw InputError(prefix + ".min_gap_m = " + FormatValue(min_gap_m) + ": must be >= 0");
}

double IdmEquilibrium::DensityAt(double v) const {
  if (!(v > 0.0)) return JamDensity();
  if (v >= desired_speed_mps) return 0.0;
  const double root = std::sqrt(1.0 - std::pow(v / desired_speed_mps, delta));
  return 1.0 / ((min_gap_m + v * time_headway_s) / root + length_m);
}

double IdmEquilibrium::SpeedAt(double k) const {
  if (!(k > 0.0)) return desired_speed_mps;
  if (k >= JamDensity()) return 0.0;
  // DensityAt is strictly decreasing on [0, v0]: bisect until the interval cannot shrink.
  double lo = 0.0, hi = desired_speed_mps;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (!(mid > lo && mid < hi)) break;
    if (DensityAt(mid) > k)
      lo = mid;
    else
      hi = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace vsl::microsim
