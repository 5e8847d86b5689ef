// `vsl analyze --config F`: can this corridor be controlled at all? Prints, as key=value
// lines, the bottleneck zone's metered capacity and dropped discharge, the AV meter
// ceiling q_meter(w) for the configured alpha, the bound on the throughput gain that
// follows from them, and the demand's excess volume above the metered capacity
// (src/design/controllability.h has the equations). A bound <= 0 is an answer, not bad
// input: exit 0 with `controllable=0` and a one-line `reason=`. Bad input: exit 2.
//
// A `vsl microsim` config ([corridor] instead of [road]) gets the same bound in the SUMO
// corridor's own terms, from what the planner is given and what SUMO measured: the planner's
// FD ([fd]) and AV law ([buffer]), the zone's measured capacity ([buffer]
// metered_capacity_veh_per_s) and dropped discharge ([analysis] dropped_discharge_veh_per_s;
// `vsl calibrate` writes both), the demand of [demand] and [ramps], all counted where the
// microsim counts its throughput: the mainline downstream of the zone. With ramps, 1 -
// ramps.off_share of the metered mainline flow passes there and the on-ramp joins unmetered
// (controllability.h, step 4). It also prints what the planner's own design meters
// (design_*): the design aims the mainline meter at (1 - margin) q_cap and knows no ramps.
//
// Where the planner's guard is on (issue 26: [guard] enabled, on by default with [action]
// off_band_veh_per_m > 0), guard_* lines follow: design::SiteGainBound of the same site
// parameters the planner's guard gets (envs::EnvConfig::SiteInput,
// closed_loop::MicrosimSiteInput), signed, and guard_open (1: the planner lays buffers).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "envs/env_factory.h"
#include "src/closed_loop/microsim_config.h"
#include "src/control/control_options.h"
#include "src/design/controllability.h"
#include "src/io/config.h"
#include "src/microsim/scenario.h"
#include "src/model/dynamic_zone.h"
#include "src/model/input_error.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

void PrintMeterLaw(const design::ControllabilityInput& in, double road_capacity) {
  std::printf("road_capacity_veh_per_s=%.6g\n", road_capacity);
  if (in.law.car_following) {
    std::printf("av_law=car_following\n");
    std::printf("jam_spacing_m=%.6g\n", in.law.jam_spacing_m);
    std::printf("time_headway_s=%.6g\n", in.law.time_headway_s);
  } else {
    std::printf("av_law=alpha\n");
    std::printf("alpha=%.6g\n", in.law.alpha);
  }
}

void PrintBound(const design::ControllabilityInput& in, const design::ControllabilityReport& r) {
  std::printf("min_target_speed_mps=%.6g\n", in.min_speed_mps);
  std::printf("release_margin=%.6g\n", in.margin);
  std::printf("meter_target_veh_per_s=%.6g\n", r.meter_target_veh_per_s);
  std::printf("best_meter_flow_veh_per_s=%.6g\n", r.best_meter_flow_veh_per_s);
  std::printf("best_meter_speed_mps=%.6g\n", r.best_meter_speed_mps);
  std::printf("useful_speed_range_mps=%.6g,%.6g\n", r.useful_speed_lo_mps, r.useful_speed_hi_mps);
  std::printf("rate_gain_bound_veh_per_s=%.6g\n", r.rate_gain_bound_veh_per_s);
  std::printf("rate_gain_bound_pct=%.4g\n", r.rate_gain_bound_pct);
  std::printf("peak_demand_veh_per_s=%.6g\n", r.peak_demand_veh_per_s);
  std::printf("excess_volume_veh=%.6g\n", r.excess_volume_veh);
  std::printf("point_queue_none_served_veh=%.6g\n", r.none_served_veh);
  std::printf("point_queue_meter_served_veh=%.6g\n", r.meter_served_veh);
  std::printf("throughput_gain_bound_pct=%.4g\n", r.throughput_gain_bound_pct);
}

// The guard of issue 26 (only where it is on, so that the output of a config without it is
// as before): the bound of the site parameters, by the function the planner calls.
void PrintGuard(const control::GuardOptions& guard) {
  if (!guard.enabled) return;
  const design::SiteBound b = design::SiteGainBound(guard.site);
  std::printf("guard_enabled=1\n");
  std::printf("guard_best_meter_flow_veh_per_s=%.9g\n", b.best_meter_flow_veh_per_s);
  std::printf("guard_rate_gain_veh_per_s=%.9g\n", b.rate_gain_veh_per_s);
  std::printf("guard_rate_gain_pct=%.4g\n", b.rate_gain_pct);
  std::printf("guard_platoon_locks=%d\n", b.platoon_locks ? 1 : 0);
  std::printf("guard_open=%d\n", b.positive() ? 1 : 0);
}

// The authors' zone law (zone_law.h, "idm_equilibrium"; issue 25), per lane: the static
// flux curve q(k) = k c v_e(k) and its peak, the free state's capacity with the braking lag
// (arrivals at the IDM's v0), the vehicle count above which the zone's flux falls as it
// fills (the collapse threshold), the static fixed point of a zone fed by its own queue
// (every vehicle at the IDM spacing of V_BN: k <- k_e(c v_e(k)) rises to the jam density,
// flux 0; what it really discharges then is dynamic: [analysis] dropped_discharge_veh_per_s,
// measured by `vsl calibrate`), and the buffer's bound against the baseline that no control
// produces: with the peak demand at or below the free capacity `none` stays free (if
// nothing perturbs it) and passes the demand, so no buffer gains; above it `none` collapses
// to the dropped discharge and a meter that keeps the zone free passes at most
// min(peak demand, free capacity).
void PrintIdmZone(const microsim::MicrosimOptions& sim, const design::ControllabilityInput& in,
                  double q_drop) {
  const microsim::ZoneLaw& z = sim.zone;
  const microsim::ZoneFluxPeak peak = z.FluxPeak();
  std::printf("zone_law=idm_equilibrium\n");
  std::printf("zone_coefficient=%.6g\n", z.coefficient);
  std::printf("zone_forced_decel_mps2=%.6g\n", z.forced_decel_mps2);
  std::printf("zone_idm_desired_speed_mps=%.6g\n", z.idm.desired_speed_mps);
  std::printf("zone_jam_density_veh_per_km=%.6g\n", 1e3 * z.idm.JamDensity());
  for (double k = 0.0; k <= 1e3 * z.idm.JamDensity(); k += 5.0)
    std::printf("zone_density_veh_per_km=%.6g zone_limit_mps=%.6g zone_flux_veh_per_h=%.6g\n", k,
                z.SpeedLimitAt(k / 1e3), 3600.0 * z.Flux(k / 1e3));
  std::printf("zone_flux_peak_veh_per_h=%.6g\n", 3600.0 * peak.flux_veh_per_s);
  std::printf("zone_flux_peak_density_veh_per_km=%.6g\n", 1e3 * peak.density_veh_per_m);
  std::printf("zone_flux_at_50_veh_per_km_veh_per_h=%.6g\n", 3600.0 * z.Flux(0.05));
  const double entry = z.idm.desired_speed_mps;
  const double q_free = z.FreeCapacity(entry);
  microsim::ZoneFreeState at_cap;
  z.FreeState(q_free, entry, peak, &at_cap);
  std::printf("zone_free_capacity_veh_per_h=%.6g\n", 3600.0 * q_free);
  std::printf("zone_free_speed_at_capacity_mps=%.6g\n", at_cap.speed_mps);
  std::printf("zone_free_vehicles_at_capacity=%.6g\n", at_cap.vehicles);
  std::printf("zone_braking_m_at_capacity=%.6g\n", at_cap.braking_m);
  const double n_collapse = peak.density_veh_per_m * z.length_m();
  std::printf("zone_collapse_vehicles=%.6g\n", n_collapse);
  std::printf("zone_queue_fixed_point_density_veh_per_km=%.6g\n", 1e3 * z.idm.JamDensity());
  std::printf("zone_queue_fixed_point_flux_veh_per_h=0\n");
  std::printf("zone_collapsed_discharge_veh_per_h=%.6g\n", 3600.0 * q_drop);
  double peak_demand = 0.0;
  for (double t = 0.0; t <= sim.duration_s; t += 1.0)
    peak_demand = std::max(peak_demand, in.demand(t));
  std::printf("zone_peak_demand_veh_per_h=%.6g\n", 3600.0 * peak_demand);
  microsim::ZoneFreeState at_demand;
  const bool free = z.FreeState(peak_demand / sim.lanes, entry, peak, &at_demand);
  if (free) {
    std::printf("zone_free_vehicles_at_peak_demand=%.6g\n", at_demand.vehicles);
    std::printf("zone_collapse_margin_vehicles=%.6g\n", n_collapse - at_demand.vehicles);
  }
  std::printf("zone_none_state=%s\n", free ? "free" : "collapses");
  const double served = std::min(peak_demand, sim.lanes * q_free);
  std::printf("zone_buffer_bound_pct=%.4g\n", free ? 0.0 : 100.0 * (served / q_drop - 1.0));
  std::printf("zone_buffer_bound_if_collapsed_pct=%.4g\n", 100.0 * (served / q_drop - 1.0));
}

// The microsim branch (header comment). Everything is read and checked before anything is
// printed, so bad input prints nothing but the error.
int AnalyzeMicrosim(io::Config& cfg, const std::string& config_path, double speed_step) {
  const microsim::MicrosimOptions sim = microsim::ParseMicrosimOptions(cfg);
  const closed_loop::MicrosimAction action = closed_loop::ParseMicrosimAction(cfg);
  const control::ControlOptions plan = closed_loop::ParseMicrosimPlan(cfg, sim, action);
  const design::DesignOptions& design = plan.design;
  const double q_drop = control::ParseDroppedDischarge(cfg, design);
  cfg.IgnoreTables({"policy"});
  cfg.CheckAllKeysUsed();

  // The site parameters of the closed loop's guard (src/closed_loop/microsim_config.h).
  design::ControllabilityInput in = closed_loop::MicrosimSiteInput(sim, design, q_drop);
  for (double w = 0.0; w < in.road.gamma_mps; w += speed_step) in.table_speeds_mps.push_back(w);
  const design::ControllabilityReport r = design::AnalyzeControllability(in);
  // The planner's design: AVs at the speed that meters (1 - margin) q_cap on the mainline.
  const double design_metered = r.meter_target_veh_per_s;
  const std::optional<double> design_speed = design::MeterSpeed(in.road, in.law, design_metered);
  const double design_at_bottleneck = in.AtBottleneck(design_metered);

  std::printf("config=%s\n", config_path.c_str());
  std::printf("scenario=microsim\n");
  std::printf("lanes=%d\n", sim.lanes);
  PrintMeterLaw(in, r.road_capacity_veh_per_s);
  std::printf("meter_ceiling_veh_per_s=%.6g\n", r.meter_ceiling_veh_per_s);
  std::printf("meter_ceiling_speed_mps=%.6g\n", r.meter_ceiling_speed_mps);
  std::printf("metered_capacity_veh_per_s=%.6g\n", r.metered_capacity_veh_per_s);
  std::printf("dropped_discharge_veh_per_s=%.6g\n", r.dropped_discharge_veh_per_s);
  std::printf("capacity_drop_pct=%.4g\n", 100.0 * r.capacity_drop_fraction);
  std::printf("through_share=%.6g\n", in.through_share);
  std::printf("joining_veh_per_s=%.6g\n", in.joining_veh_per_s);
  for (size_t k = 0; k < r.table_speeds_mps.size(); ++k)
    std::printf("meter_speed_mps=%.6g meter_flow_veh_per_s=%.6g at_bottleneck_veh_per_s=%.6g\n",
                r.table_speeds_mps[k], r.table_meter_flow_veh_per_s[k],
                in.AtBottleneck(r.table_meter_flow_veh_per_s[k]));
  PrintBound(in, r);
  std::printf("best_metered_flow_veh_per_s=%.6g\n", r.best_metered_flow_veh_per_s);
  std::printf("design_meter_flow_veh_per_s=%.6g\n", design_metered);
  if (design_speed) std::printf("design_meter_speed_mps=%.6g\n", *design_speed);
  std::printf("design_at_bottleneck_veh_per_s=%.6g\n", design_at_bottleneck);
  std::printf("design_rate_gain_pct=%.4g\n", 100.0 * (design_at_bottleneck - q_drop) / q_drop);
  if (design.law.car_following) {
    // One lane (issue 16): the meter is a train of platoons, each at the car-following
    // spacing behind its AV. Inside the zone a platoon drives at the largest fixed point
    // of v = V_BN(1 / (s + v T)) (zone_law.h PlatoonSpeed). At the congested limit the
    // platoon holds the zone broken down, and a broken-down zone passes at most its
    // dropped discharge: then no platoon meter gains throughput, whatever the bound above.
    const double v_p = sim.zone.PlatoonSpeed(design.law.jam_spacing_m, design.law.time_headway_s);
    const bool locks = in.platoon_locks;  // ZoneLaw::PlatoonLocks, as the guard's
    std::printf("zone_platoon_density_at_limit_veh_per_m=%.6g\n",
                microsim::ZoneLaw::PlatoonDensity(
                    design.law.jam_spacing_m, design.law.time_headway_s, sim.zone.speed_limit_mps));
    if (sim.zone.kind == microsim::ZoneLawKind::kPiecewiseLinear)
      std::printf("zone_onset_density_veh_per_m=%.6g\n", sim.zone.onset_density_veh_per_m);
    std::printf("zone_platoon_speed_mps=%.6g\n", v_p);
    std::printf("zone_platoon_locks=%d\n", locks ? 1 : 0);
    if (locks) std::printf("platoon_throughput_bound_pct=0\n");
  }
  if (sim.zone.kind == microsim::ZoneLawKind::kIdmEquilibrium) PrintIdmZone(sim, in, q_drop);
  std::printf("controllable=%d\n", r.controllable ? 1 : 0);
  if (!r.controllable) std::printf("reason=%s\n", r.reason.c_str());
  PrintGuard(plan.guard);
  return 0;
}

}  // namespace

int RunAnalyze(int argc, char** argv) {
  CLI::App app{"Can this corridor be controlled? Meter ceiling vs capacity drop (key=value).",
               "vsl analyze"};
  std::string config_path;
  std::vector<std::string> sets;
  double speed_step = 1.0;
  app.add_option("--config", config_path, "environment config (TOML)")->required();
  app.add_option("--set", sets, "dotted.key=value override");
  app.add_option("--speed-step", speed_step, "AV speed step of the meter table (m/s)")
      ->check(CLI::PositiveNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  io::Config cfg = io::Config::LoadFile(config_path, sets);
  if (!cfg.root().Has("road") && cfg.root().Has("corridor"))
    return AnalyzeMicrosim(cfg, config_path, speed_step);
  const envs::EnvConfig env = envs::ParseEnvConfig(cfg.root());
  cfg.IgnoreTables({"train", "agent", "output", "eval"});
  cfg.CheckAllKeysUsed();

  const model::ZoneSpec& zone = env.road.zones[env.BottleneckZone()];
  const double rho_max = env.road.rho_max_veh_per_m;
  const design::DesignOptions design = env.PipelineOptions().design;
  auto capacity = [&](double severity) {
    return model::ComputeDynamicZoneCapacity(env.ZoneLawAtSeverity(severity), zone.speed_limit_mps,
                                             rho_max);
  };
  const model::DynamicZoneCapacity nominal = capacity(1.0);

  // The site parameters of the env's guard (envs/env_config.h SiteInput).
  design::ControllabilityInput in = env.SiteInput();
  for (double w = 0.0; w < in.road.gamma_mps; w += speed_step) in.table_speeds_mps.push_back(w);
  const design::ControllabilityReport r = design::AnalyzeControllability(in);

  std::printf("config=%s\n", config_path.c_str());
  PrintMeterLaw(in, r.road_capacity_veh_per_s);
  std::printf("meter_ceiling_veh_per_s=%.6g\n", r.meter_ceiling_veh_per_s);
  std::printf("meter_ceiling_speed_mps=%.6g\n", r.meter_ceiling_speed_mps);
  std::printf("metered_capacity_veh_per_s=%.6g\n", r.metered_capacity_veh_per_s);
  std::printf("metered_density_veh_per_m=%.6g\n", nominal.metered_density_veh_per_m);
  std::printf("dropped_discharge_veh_per_s=%.6g\n", r.dropped_discharge_veh_per_s);
  std::printf("capacity_drop_pct=%.4g\n", 100.0 * r.capacity_drop_fraction);
  for (double s : {env.episode.severity_min, env.episode.severity_max}) {
    const model::DynamicZoneCapacity c = capacity(s);
    std::printf("severity=%.6g metered_capacity_veh_per_s=%.6g dropped_discharge_veh_per_s=%.6g\n",
                s, c.metered_capacity_veh_per_s, c.overloaded_discharge_veh_per_s);
  }
  for (size_t k = 0; k < r.table_speeds_mps.size(); ++k)
    std::printf("meter_speed_mps=%.6g meter_flow_veh_per_s=%.6g\n", r.table_speeds_mps[k],
                r.table_meter_flow_veh_per_s[k]);
  PrintBound(in, r);
  if (r.best_meter_speed_mps > 0.0) {
    // P5 of buffer_design.h: the stretch holds a stored vehicle at most l_max / u_b.
    const double l_max = std::min(design.max_buffer_length_m, zone.start_m);
    std::printf("max_hold_time_s=%.6g\n", l_max / r.best_meter_speed_mps);
  }
  std::printf("controllable=%d\n", r.controllable ? 1 : 0);
  if (!r.controllable) std::printf("reason=%s\n", r.reason.c_str());
  PrintGuard(env.PipelineOptions().guard);
  return 0;
}

}  // namespace vsl::tools
