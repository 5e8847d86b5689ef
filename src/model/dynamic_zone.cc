// Dynamic bottleneck zones; see dynamic_zone.h (DESIGN.md section 3, the paper's weaving
// area) for the law and the capacity-drop argument.
#include "src/model/dynamic_zone.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "src/model/step_kernels.h"

namespace vsl::model {

double DynamicZoneSpeed(const DynamicZoneLaw& law, double speed_limit_mps, double rho_bar) {
  if (law.tabulated()) {
    const std::vector<double>& k = law.table_density_veh_per_m;
    const std::vector<double>& v = law.table_speed_mps;
    if (!(rho_bar > k.front())) return v.front();  // NaN too: the first point
    if (rho_bar >= k.back()) return v.back();
    // k[i - 1] < rho_bar <= k[i], i >= 1; at a table point the value is exact.
    const std::size_t i =
        static_cast<std::size_t>(std::lower_bound(k.begin(), k.end(), rho_bar) - k.begin());
    if (rho_bar == k[i]) return v[i];
    const double s = (rho_bar - k[i - 1]) / (k[i] - k[i - 1]);
    return v[i - 1] + s * (v[i] - v[i - 1]);
  }
  const double a = law.onset_density_veh_per_m;
  const double b = law.full_density_veh_per_m;
  if (rho_bar <= a) return speed_limit_mps;
  if (rho_bar >= b) return law.congested_speed_limit_mps;
  const double s = (rho_bar - a) / (b - a);
  return speed_limit_mps + s * (law.congested_speed_limit_mps - speed_limit_mps);
}

DynamicZoneLaw ScaleZoneDrop(const DynamicZoneLaw& law, double speed_limit_mps, double severity) {
  DynamicZoneLaw out = law;
  out.congested_speed_limit_mps =
      speed_limit_mps - severity * (speed_limit_mps - law.congested_speed_limit_mps);
  if (law.tabulated() && severity != 1.0)
    for (double& v : out.table_speed_mps) v = speed_limit_mps - severity * (speed_limit_mps - v);
  return out;
}

double DynamicZoneMinSpeed(const DynamicZoneLaw& law) {
  if (!law.tabulated()) return law.congested_speed_limit_mps;
  return *std::min_element(law.table_speed_mps.begin(), law.table_speed_mps.end());
}

DynamicZoneCapacity ComputeDynamicZoneCapacity(const DynamicZoneLaw& law, double speed_limit_mps,
                                               double rho_max) {
  auto q = [&](double r) {
    return DynamicZoneSpeed(law, speed_limit_mps, r) * r * (1.0 - r / rho_max);
  };
  // q is piecewise cubic; a dense scan followed by golden-section refinement around the
  // best sample finds its maximum to round-off.
  constexpr int kSamples = 4096;
  int best = 0;
  double best_q = -1.0;
  for (int i = 0; i <= kSamples; ++i) {
    const double r = rho_max * i / kSamples;
    const double v = q(r);
    if (v > best_q) {
      best_q = v;
      best = i;
    }
  }
  double lo = rho_max * std::max(0, best - 1) / kSamples;
  double hi = rho_max * std::min(kSamples, best + 1) / kSamples;
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 100 && hi - lo > 1e-15 * rho_max; ++it) {
    const double c = hi - g * (hi - lo);
    const double e = lo + g * (hi - lo);
    if (q(c) >= q(e)) {
      hi = e;
    } else {
      lo = c;
    }
  }
  DynamicZoneCapacity out;
  const double r = 0.5 * (lo + hi);
  out.metered_density_veh_per_m = q(r) >= best_q ? r : rho_max * best / kSamples;
  out.metered_capacity_veh_per_s = std::max(q(r), best_q);
  out.overloaded_discharge_veh_per_s =
      DynamicZoneSpeed(law, speed_limit_mps, 0.5 * rho_max) * 0.25 * rho_max;
  return out;
}

void ApplyDynamicZones(const RoadModel& m, RoadData& d) {
  ActiveKernels().apply_dynamic_zones(m, d);
}

}  // namespace vsl::model
