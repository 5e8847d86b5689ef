#include "src/control/zone_estimate.h"

#include <algorithm>
#include <cmath>

#include "src/model/dynamic_zone.h"
#include "src/util/input_error.h"

namespace vsl::control {

namespace {
constexpr int kTableSteps = 200;  // s step 0.01 on [0, kMaxSeverity]
}  // namespace

void ZoneInputOptions::Validate(const std::string& prefix) const {
  if (!enabled) return;
  const model::ZoneSpec& z = zone;
  auto bad = [&](const char* key, double v, const std::string& need) {
    throw KeyError(prefix + "." + key, "value " + FormatValue(v) + ": " + need +
                                           " (planner.zone_inputs needs the zone's law)");
  };
  if (!std::isfinite(z.start_m)) bad("start_m", z.start_m, "must be finite");
  if (!(std::isfinite(z.end_m) && z.end_m > z.start_m))
    bad("end_m", z.end_m, "must be finite and > start_m");
  if (!(std::isfinite(z.speed_limit_mps) && z.speed_limit_mps > 0.0))
    bad("speed_limit_mps", z.speed_limit_mps, "must be finite and > 0");
  if (!z.dynamic) bad("dynamic", 0.0, "must be true");
  if (!z.law.tabulated() && !(z.law.full_density_veh_per_m > z.law.onset_density_veh_per_m &&
                              z.law.onset_density_veh_per_m >= 0.0))
    bad("full_density_veh_per_m", z.law.full_density_veh_per_m,
        "must be > onset_density_veh_per_m >= 0");
  if (!z.law.tabulated() && !(z.law.congested_speed_limit_mps > 0.0 &&
                              z.law.congested_speed_limit_mps <= z.speed_limit_mps))
    bad("congested_speed_limit_mps", z.law.congested_speed_limit_mps,
        "must be in (0, speed_limit_mps]");
}

ZoneEstimator::ZoneEstimator(const ZoneInputOptions& o, double rho_max_veh_per_m)
    : zone_(o.zone), rho_max_(rho_max_veh_per_m) {
  capacity_.resize(kTableSteps + 1);
  for (int k = 0; k <= kTableSteps; ++k) {
    const double s = kMaxSeverity * k / kTableSteps;
    // A drop of s times the calibrated one; past the limit's reach the speeds stay > 0
    // only while s (limit - g) < limit: clamp the law's speeds at 1% of the limit.
    model::DynamicZoneLaw law = model::ScaleZoneDrop(zone_.law, zone_.speed_limit_mps, s);
    const double floor = 0.01 * zone_.speed_limit_mps;
    law.congested_speed_limit_mps = std::max(law.congested_speed_limit_mps, floor);
    for (double& v : law.table_speed_mps) v = std::max(v, floor);
    capacity_[k] = model::ComputeDynamicZoneCapacity(law, zone_.speed_limit_mps, rho_max_)
                       .metered_capacity_veh_per_s;
  }
}

void ZoneEstimator::Add(double speed_mps, double density_veh_per_m, ZoneSums* s) const {
  const double f = 1.0 - density_veh_per_m / rho_max_;  // Greenshields: v = gamma_z f
  if (!(f > 0.0) || !std::isfinite(speed_mps)) return;
  const double limit = zone_.speed_limit_mps;
  const double z = limit - model::DynamicZoneSpeed(zone_.law, limit, density_veh_per_m);
  const double y = limit - speed_mps / f;
  s->zy += z * y;
  s->zz += z * z;
  s->pings += 1.0;
}

double ZoneEstimator::Severity(const ZoneSums& s) const {
  if (!(s.zz > 0.0)) return 1.0;
  return std::clamp(s.zy / s.zz, 0.0, kMaxSeverity);
}

double ZoneEstimator::Capacity(double severity) const {
  const double u = std::clamp(severity, 0.0, kMaxSeverity) / kMaxSeverity * kTableSteps;
  const int k = std::min(static_cast<int>(u), kTableSteps - 1);
  const double w = u - k;
  if (w == 0.0) return capacity_[k];
  return capacity_[k] + w * (capacity_[k + 1] - capacity_[k]);
}

}  // namespace vsl::control
