// The weaving-area law of the microsimulation (paper, "Numerical Experiments", "Test
// environment": "at each time step, we calculate the instantaneous density rho within the
// bottleneck area using the number of vehicles n_veh and the length of the bottleneck area
// L_BN. Then, we derived the corresponding bottleneck speed V_BN using a fundamental
// diagram").
//
// Law (the piecewise-linear law of src/model/dynamic_zone.h, model::DynamicZoneSpeed, on
// one lane):
//   rho = n / ((end_m - start_m) lanes)                       (veh/m per mainline lane)
//   V_BN(rho) = speed_limit                                  for rho <= onset,
//             = linear down to congested_speed_limit         at rho = full,
//             = congested_speed_limit                        for rho >= full.
// V_BN is imposed as the zone's speed limit (libsumo Edge::setMaxSpeed) before every step.
// The law is a speed *limit*, not a speed: the IDM drivers inside the zone add their own
// equilibrium gap on top (configs/microsim.toml explains how the congested limit was
// chosen so that the overloaded zone discharges what the PDE zone does per lane).
#ifndef VSL_SRC_MICROSIM_ZONE_LAW_H_
#define VSL_SRC_MICROSIM_ZONE_LAW_H_

#include <string>

namespace vsl::microsim {

struct ZoneLaw {
  double start_m = 9000.0;        // upstream end of the weaving zone (m from the corridor start)
  double end_m = 9600.0;          // downstream end: the throughput probe
  double speed_limit_mps = 30.0;  // limit at and below onset density
  double onset_density_veh_per_m = 0.0075;  // the limit starts to fall above this
  double full_density_veh_per_m = 0.04;     // ... reaching the congested limit here
  double congested_speed_limit_mps = 8.0;   // limit at and above full density (> 0)
  int lanes = 1;  // mainline lanes (corridor.lanes; an auxiliary lane's vehicles count too)

  // Throws vsl::InputError naming `prefix`.<key> and the value.
  void Validate(const std::string& prefix = "zone") const;
  double length_m() const { return end_m - start_m; }
  // rho = n / (L_zone lanes) (veh/m per lane).
  double Density(int vehicles) const { return vehicles / (length_m() * lanes); }
  // V_BN(n / L_zone), see the header comment.
  double SpeedLimit(int vehicles) const;
  // V_BN at a per-lane density (SpeedLimit(n) == SpeedLimitAt(Density(n))).
  double SpeedLimitAt(double rho_veh_per_m) const;
  // The speed of a compact platoon inside the zone (issue 16, one lane). A platoon at the
  // car-following equilibrium of speed v (spacing s + v T, s = jam_spacing_m, T =
  // time_headway_s; the AV law of flux.h CarFollowingFlow) fills its lane at
  // rho_cf(v) = 1 / (s + v T), and inside the zone it drives at most V_BN(rho_cf(v)).
  // V_BN(rho_cf(v)) grows with v, so a platoon that enters at the speed limit slows to the
  // largest fixed point v* = V_BN(rho_cf(v*)) <= speed_limit_mps and no further; the
  // monotone iteration v <- V_BN(rho_cf(v)) from the limit converges to it. v* ==
  // congested_speed_limit_mps means that a compact platoon holds the zone at its congested
  // limit: it then passes at most the zone's dropped discharge, whatever fed it.
  // s > 0, T >= 0 (InputError otherwise).
  double PlatoonSpeed(double jam_spacing_m, double time_headway_s) const;
  // The lock of `vsl analyze` and of the guard (issue 26): v* is not above the congested
  // limit, so no platoon meter gains throughput here.
  bool PlatoonLocks(double jam_spacing_m, double time_headway_s) const {
    return !(PlatoonSpeed(jam_spacing_m, time_headway_s) > congested_speed_limit_mps);
  }
  // rho_cf(v) = 1 / (s + v T): the lane density of that platoon at speed v.
  static double PlatoonDensity(double jam_spacing_m, double time_headway_s, double v_mps) {
    return 1.0 / (jam_spacing_m + v_mps * time_headway_s);
  }
};

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_ZONE_LAW_H_
