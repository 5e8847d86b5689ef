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

double ZoneLaw::SpeedLimit(int vehicles) const {
  model::DynamicZoneLaw law;
  law.onset_density_veh_per_m = onset_density_veh_per_m;
  law.full_density_veh_per_m = full_density_veh_per_m;
  law.congested_speed_limit_mps = congested_speed_limit_mps;
  return model::DynamicZoneSpeed(law, speed_limit_mps, Density(vehicles));
}

}  // namespace vsl::microsim
