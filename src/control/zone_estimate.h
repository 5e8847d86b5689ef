// The day's capacity of the bottleneck zone from the AVs' pings (issue 27, item 5, session
// 11; opt-in, planner.zone_inputs). The zone's speed limit follows its own law of its mean
// density, and the day scales the law's speed drop by a severity s (src/model/
// dynamic_zone.h ScaleZoneDrop): gamma_z(rho) = limit - s (limit - g(rho)), g the
// calibrated law at s = 1. An AV inside the zone [start_m, end_m] that pings speed v and a
// space gap (its local density k = planner.lanes_per_profile / (gap + vehicle_length_m),
// fusion.h DensityOfGap) drives, on the Greenshields FD of the zone (rho_max of the design's
// FD), at v = gamma_z(k) (1 - k / rho_max); so each ping gives
//   y = limit - v / (1 - k / rho_max) = s z,   z = limit - g(k),
// and the day's least-squares severity over the pings seen so far is
//   s_hat = sum z y / sum z^2
// (the day's severity is constant: running sums, carried between updates like the memory
// ring). A ping without a gap, outside the zone, or at a density where the law is flat
// (z = 0) adds nothing; with sum z^2 = 0 s_hat is 1 (the calibrated law). s_hat is clamped
// to [0, kMaxSeverity]. From it the capacity estimate q_cap(s_hat) =
// ComputeDynamicZoneCapacity(ScaleZoneDrop(g, limit, s_hat)), tabulated at construction on
// s = 0, 0.01, ..., kMaxSeverity and linear between (an update does not rescan the law).
//
// Beside it the zone's fresh density: the mean k of this update's new pings in the zone,
// or, with none, the lane's density estimate at the zone's middle, linear on the planner
// grid (pipeline.h step 4; the FD of the fused speed where no gap was read).
//
// The two numbers (q_cap_hat veh/s, rho_zone veh/m) follow the speeds (and densities) in
// the policy's observation row (pipeline.h SiteObservations). docs/results.md (issue 27,
// session 11) measures how well s_hat separates the days.
#ifndef VSL_SRC_CONTROL_ZONE_ESTIMATE_H_
#define VSL_SRC_CONTROL_ZONE_ESTIMATE_H_

#include <cstddef>
#include <string>
#include <vector>

#include "src/model/road.h"

namespace vsl::control {

// Elements the zone inputs add to an observation row: q_cap_hat, rho_zone.
constexpr std::size_t kZoneInputs = 2;
constexpr double kMaxSeverity = 2.0;

// planner.zone_inputs and the zone it estimates. The env fills zone from its own bottleneck
// zone ([[road.zone]], the law at severity 1: never the episode's draw); `vsl plan` and
// `vsl microsim` read it from a [zone_inputs] table with the keys of [[road.zone]].
struct ZoneInputOptions {
  bool enabled = false;
  model::ZoneSpec zone;  // start_m < end_m, speed_limit_mps, dynamic law at severity 1
  // vsl::KeyError naming <prefix>.<key> (prefix "zone_inputs"; enabled is planner.zone_inputs).
  void Validate(const std::string& prefix = "zone_inputs") const;
};

// Running sums of one lane (header): sum z y, sum z^2, the pings used.
struct ZoneSums {
  double zy = 0.0;
  double zz = 0.0;
  double pings = 0.0;
  bool operator==(const ZoneSums& o) const { return zy == o.zy && zz == o.zz && pings == o.pings; }
};

class ZoneEstimator {
 public:
  ZoneEstimator() = default;
  // o validated; rho_max: the design FD's jam density.
  ZoneEstimator(const ZoneInputOptions& o, double rho_max_veh_per_m);
  bool Inside(double x_m) const { return x_m >= zone_.start_m && x_m <= zone_.end_m; }
  // One ping inside the zone: speed (m/s) and local density k (veh/m). Adds z y, z^2 to *s.
  void Add(double speed_mps, double density_veh_per_m, ZoneSums* s) const;
  // s_hat (header): 1 when s.zz = 0, else clamped to [0, kMaxSeverity].
  double Severity(const ZoneSums& s) const;
  // q_cap at severity s (table, linear between its points; exact at them).
  double Capacity(double severity) const;
  const model::ZoneSpec& zone() const { return zone_; }

 private:
  model::ZoneSpec zone_;
  double rho_max_ = 0.0;
  std::vector<double> capacity_;  // at s = k / kTableSteps * kMaxSeverity
};

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_ZONE_ESTIMATE_H_
