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
//
// Law "idm_equilibrium" (the paper's authors' law, issue 25; their public code of the same
// months, ../shared/notes/paper_simulator_anchor.md):
//   rho  = n / ((end_m - start_m) lanes),   n = every vehicle on the zone (AVs included),
//   V_BN = c v_e(rho),   v_e = the inverse of the humans' IDM equilibrium k(v)
//          (idm_equilibrium.h; exact, from the human vType: v0 = speed_factor x the corridor
//          limit, T, s0, l, delta), c = coefficient (0.6 in their final runs).
// Enforcement (microsim.h): before every step each vehicle on the zone whose speed is at or
// above V_BN is commanded v - forced_decel_mps2 dt (libsumo Vehicle::setSpeed, SUMO's
// safe-speed checks on, so the step's speed is min(IDM, that): the leader is never
// ignored); below V_BN it drives its own IDM. The zone's speed limit is never changed (the
// IDM's desired speed stays v0). avs_controlled = false: the AVs inside the zone drive as
// humans (the authors' choice); true: they keep their controller, and the forced braking
// caps its command.
// The zone's flux per lane is q(rho) = rho V_BN(rho); with their IDM (v0 33, T 1, s0 2,
// l 4, delta 4) and c = 0.6 it peaks at about 1563 veh/h near 37 veh/km.
#ifndef VSL_SRC_MICROSIM_ZONE_LAW_H_
#define VSL_SRC_MICROSIM_ZONE_LAW_H_

#include <string>

#include "src/microsim/idm_equilibrium.h"

namespace vsl::microsim {

enum class ZoneLawKind { kPiecewiseLinear = 0, kIdmEquilibrium = 1 };
// "piecewise_linear" / "idm_equilibrium" (config names).
const char* ZoneLawKindName(ZoneLawKind kind);
bool ParseZoneLawKind(const std::string& name, ZoneLawKind* kind);

// The zone flux's maximum (ZoneLaw::FluxPeak).
struct ZoneFluxPeak {
  double density_veh_per_m = 0.0;  // per lane
  double flux_veh_per_s = 0.0;     // per lane
};

// The free state of the IDM-equilibrium zone at a steady inflow (ZoneLaw::FreeState).
struct ZoneFreeState {
  double speed_mps = 0.0;       // V = V_BN(n / L), the speed the zone's vehicles brake to
  double vehicles = 0.0;        // n = q tau: vehicles in the zone
  double time_in_zone_s = 0.0;  // tau
  double braking_m = 0.0;       // distance spent above V (braking at forced_decel_mps2)
};

struct ZoneLaw {
  ZoneLawKind kind = ZoneLawKind::kPiecewiseLinear;
  double start_m = 9000.0;        // upstream end of the weaving zone (m from the corridor start)
  double end_m = 9600.0;          // downstream end: the throughput probe
  double speed_limit_mps = 30.0;  // limit at and below onset density
  double onset_density_veh_per_m = 0.0075;  // the limit starts to fall above this
  double full_density_veh_per_m = 0.04;     // ... reaching the congested limit here
  double congested_speed_limit_mps = 8.0;   // limit at and above full density (> 0)
  int lanes = 1;  // mainline lanes (corridor.lanes; an auxiliary lane's vehicles count too)
  // "idm_equilibrium" (header comment).
  double coefficient = 0.6;        // c
  double forced_decel_mps2 = 1.0;  // the forced braking of a vehicle at or above V_BN
  bool avs_controlled = true;      // false: AVs in the zone drive as humans
  IdmEquilibrium idm;              // the humans' IDM (set from [human], not a [zone] key)

  // Throws vsl::InputError naming `prefix`.<key> and the value.
  void Validate(const std::string& prefix = "zone") const;
  double length_m() const { return end_m - start_m; }
  // rho = n / (L_zone lanes) (veh/m per lane).
  double Density(int vehicles) const { return vehicles / (length_m() * lanes); }
  // V_BN(n / L_zone), see the header comment.
  double SpeedLimit(int vehicles) const;
  // V_BN at a per-lane density (SpeedLimit(n) == SpeedLimitAt(Density(n))).
  double SpeedLimitAt(double rho_veh_per_m) const;
  // True when the law holds the zone broken down at this density: the piecewise law at its
  // congested limit (rho >= full density), the IDM-equilibrium law on the falling branch
  // of its flux (rho above `peak`'s density; pass FluxPeak(), computed once: it costs a
  // scan).
  bool Congested(double rho_veh_per_m, const ZoneFluxPeak& peak) const;
  // q(rho) = rho V_BN(rho) (veh/s per lane).
  double Flux(double rho_veh_per_m) const { return rho_veh_per_m * SpeedLimitAt(rho_veh_per_m); }
  // The largest q(rho) over [0, the density ceiling] (the IDM jam density 1 / (s0 + l) for
  // "idm_equilibrium", 1 / (length 1 m) otherwise): a scan at 1e-5 veh/m, refined by golden
  // section around the best knot (q is unimodal for both laws).
  ZoneFluxPeak FluxPeak() const;
  // The IDM-equilibrium zone fed at a steady flow q (veh/s per lane) by vehicles that
  // enter at entry_mps >= V (the braking lag, issue 25): each brakes at forced_decel_mps2
  // from entry_mps to V over (entry^2 - V^2) / (2 b) (or through the whole zone, if that is
  // longer), then drives at V; it spends tau(V) in the zone, which then holds n = q tau(V)
  // vehicles, and V must equal V_BN(n / L). The free state is the largest such V (a
  // bisection on the last sign change of V_BN(q tau(V) / L) - V over a 1e-2 m/s scan) with
  // the zone still on the rising branch of its flux (n / L at most FluxPeak's density: a
  // root beyond it is the congested branch, not a free zone); none (returns false) above
  // the free capacity. "idm_equilibrium" only.
  // `peak` is FluxPeak() (it costs a scan: compute it once).
  bool FreeState(double q_veh_per_s, double entry_mps, const ZoneFluxPeak& peak,
                 ZoneFreeState* state) const;
  // The largest q with a free state (bisection on q to 1e-9 veh/s): what the zone passes,
  // unbroken, from arrivals at entry_mps. With entry at v0 it lies above the static flux
  // peak (vehicles spend the braking stretch faster than V_BN).
  double FreeCapacity(double entry_mps, const ZoneFluxPeak& peak) const;
  // Whether the forced braking enforces V_BN (per vehicle) instead of a lane speed limit.
  bool PerVehicle() const { return kind == ZoneLawKind::kIdmEquilibrium; }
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
  // The lock of `vsl analyze` and of the guard (issue 26): no platoon meter gains
  // throughput here. Piecewise-linear law: v* is not above the congested limit; the authors'
  // law, which has no congested limit: the platoon's density rho_cf(v*) lies on the falling
  // branch of the zone's flux (Congested).
  bool PlatoonLocks(double jam_spacing_m, double time_headway_s) const;
  // rho_cf(v) = 1 / (s + v T): the lane density of that platoon at speed v.
  static double PlatoonDensity(double jam_spacing_m, double time_headway_s, double v_mps) {
    return 1.0 / (jam_spacing_m + v_mps * time_headway_s);
  }
};

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_ZONE_LAW_H_
