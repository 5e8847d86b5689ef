#include "src/microsim/zone_law.h"

#include <cmath>

#include "src/model/dynamic_zone.h"
#include "src/model/input_error.h"

namespace vsl::microsim {

void ZoneLaw::Validate(const std::string& prefix) const {
  auto fail = [&](const char* key, double v, const std::string& rule) {
    throw InputError(prefix + "." + key + " = " + FormatValue(v) + ": " + rule);
  };
  if (!(std::isfinite(start_m) && start_m > 0.0)) fail("start_m", start_m, "must be > 0");
  if (!(std::isfinite(end_m) && end_m > start_m))
    fail("end_m", end_m, "must be greater than start_m = " + FormatValue(start_m));
  if (!(std::isfinite(speed_limit_mps) && speed_limit_mps > 0.0))
    fail("speed_limit_mps", speed_limit_mps, "must be > 0");
  if (!(std::isfinite(onset_density_veh_per_m) && onset_density_veh_per_m >= 0.0))
    fail("onset_density_veh_per_m", onset_density_veh_per_m, "must be >= 0");
  if (!(std::isfinite(full_density_veh_per_m) && full_density_veh_per_m > onset_density_veh_per_m))
    fail("full_density_veh_per_m", full_density_veh_per_m,
         "must be greater than onset_density_veh_per_m = " + FormatValue(onset_density_veh_per_m));
  if (!(std::isfinite(congested_speed_limit_mps) && congested_speed_limit_mps > 0.0 &&
        congested_speed_limit_mps <= speed_limit_mps))
    fail("congested_speed_limit_mps", congested_speed_limit_mps,
         "must be in (0, speed_limit_mps = " + FormatValue(speed_limit_mps) + "]");
}

double ZoneLaw::SpeedLimit(int vehicles) const { return SpeedLimitAt(Density(vehicles)); }

double ZoneLaw::SpeedLimitAt(double rho_veh_per_m) const {
  model::DynamicZoneLaw law;
  law.onset_density_veh_per_m = onset_density_veh_per_m;
  law.full_density_veh_per_m = full_density_veh_per_m;
  law.congested_speed_limit_mps = congested_speed_limit_mps;
  return model::DynamicZoneSpeed(law, speed_limit_mps, rho_veh_per_m);
}

double ZoneLaw::PlatoonSpeed(double jam_spacing_m, double time_headway_s) const {
  if (!(std::isfinite(jam_spacing_m) && jam_spacing_m > 0.0))
    throw InputError("zone platoon: jam spacing " + FormatValue(jam_spacing_m) + " must be > 0");
  if (!(std::isfinite(time_headway_s) && time_headway_s >= 0.0))
    throw InputError("zone platoon: time headway " + FormatValue(time_headway_s) + " must be >= 0");
  // Monotone (non-increasing) iteration of an increasing map bounded below by the
  // congested limit: converges to the largest fixed point at or below the limit.
  double v = speed_limit_mps;
  for (int k = 0; k < 100000; ++k) {
    const double next = SpeedLimitAt(PlatoonDensity(jam_spacing_m, time_headway_s, v));
    if (!(next < v - 1e-12)) return std::min(v, next);
    v = next;
  }
  return v;
}

}  // namespace vsl::microsim
