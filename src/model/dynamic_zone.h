// Dynamic bottleneck zones (DESIGN.md section 3; the paper's simulated weaving area): the
// zone's speed limit follows the zone's own fundamental diagram of its mean density,
// gamma_z(rho_bar) (DynamicZoneLaw in road.h, piecewise linear). Overloading the zone
// lowers its discharge (capacity drop): with demand above capacity the zone settles at the
// Greenshields critical density rho_max / 2 and discharges
//   q_drop = gamma_z(rho_max / 2) rho_max / 4,
// below the metered capacity q_cap = max_rho gamma_z(rho) rho (1 - rho / rho_max).
#ifndef VSL_SRC_MODEL_DYNAMIC_ZONE_H_
#define VSL_SRC_MODEL_DYNAMIC_ZONE_H_

#include "src/model/road.h"

namespace vsl::model {

// gamma_z(rho_bar) of DynamicZoneLaw (piecewise linear or tabulated). Out of line, so
// that every instruction-set path of the step kernels calls the same code (same bits).
double DynamicZoneSpeed(const DynamicZoneLaw& law, double speed_limit_mps, double rho_bar);

// The law with its speed drop below speed_limit scaled by `severity` (the env's and the TSE
// days' per-episode draw): congested' = limit - severity (limit - congested), and so each
// point of a table. severity 1 returns a table unchanged (its points stay exact).
DynamicZoneLaw ScaleZoneDrop(const DynamicZoneLaw& law, double speed_limit_mps, double severity);

// The law's lowest speed: congested_speed_limit, or the table's smallest speed.
double DynamicZoneMinSpeed(const DynamicZoneLaw& law);

struct DynamicZoneCapacity {
  double metered_capacity_veh_per_s = 0.0;      // max_rho gamma_z(rho) f(1, rho)
  double metered_density_veh_per_m = 0.0;       // argmax (free side)
  double overloaded_discharge_veh_per_s = 0.0;  // gamma_z(rho_max / 2) rho_max / 4
};
DynamicZoneCapacity ComputeDynamicZoneCapacity(const DynamicZoneLaw& law, double speed_limit_mps,
                                               double rho_max);

// Writes gamma_z(mean density of the zone) into d.gamma for every dynamic zone of m.
void ApplyDynamicZones(const RoadModel& m, RoadData& d);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_DYNAMIC_ZONE_H_
