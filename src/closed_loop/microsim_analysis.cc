// The SUMO corridor's controllability report (microsim_analysis.h).
#include "src/closed_loop/microsim_analysis.h"

#include <algorithm>
#include <optional>

#include "src/control/control_options.h"
// design::AnalyzeControllability comes with the control floor's report (closed_loop sees
// control, not design: tests/tools/layering_test.cc).
#include "src/closed_loop/microsim_config.h"
#include "src/control/controllability_report.h"
#include "src/microsim/scenario.h"
#include "src/microsim/zone_law.h"

namespace vsl::closed_loop {

namespace {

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
void AddIdmZone(const microsim::MicrosimOptions& sim, const design::ControllabilityInput& in,
                double q_drop, io::KeyValueReport* out) {
  const microsim::ZoneLaw& z = sim.zone;
  const microsim::ZoneFluxPeak peak = z.FluxPeak();
  out->Text("zone_law", "idm_equilibrium");
  out->Number("zone_coefficient", z.coefficient);
  out->Number("zone_forced_decel_mps2", z.forced_decel_mps2);
  out->Number("zone_idm_desired_speed_mps", z.idm.desired_speed_mps);
  out->Number("zone_jam_density_veh_per_km", 1e3 * z.idm.JamDensity());
  for (double k = 0.0; k <= 1e3 * z.idm.JamDensity(); k += 5.0)
    out->Row("zone_flux_table",
             {io::ReportField::Number("zone_density_veh_per_km", k),
              io::ReportField::Number("zone_limit_mps", z.SpeedLimitAt(k / 1e3)),
              io::ReportField::Number("zone_flux_veh_per_h", 3600.0 * z.Flux(k / 1e3))});
  out->Number("zone_flux_peak_veh_per_h", 3600.0 * peak.flux_veh_per_s);
  out->Number("zone_flux_peak_density_veh_per_km", 1e3 * peak.density_veh_per_m);
  out->Number("zone_flux_at_50_veh_per_km_veh_per_h", 3600.0 * z.Flux(0.05));
  const double entry = z.idm.desired_speed_mps;
  const double q_free = z.FreeCapacity(entry, peak);
  microsim::ZoneFreeState at_cap;
  z.FreeState(q_free, entry, peak, &at_cap);
  out->Number("zone_free_capacity_veh_per_h", 3600.0 * q_free);
  out->Number("zone_free_speed_at_capacity_mps", at_cap.speed_mps);
  out->Number("zone_free_vehicles_at_capacity", at_cap.vehicles);
  out->Number("zone_braking_m_at_capacity", at_cap.braking_m);
  const double n_collapse = peak.density_veh_per_m * z.length_m();
  out->Number("zone_collapse_vehicles", n_collapse);
  out->Number("zone_queue_fixed_point_density_veh_per_km", 1e3 * z.idm.JamDensity());
  out->Integer("zone_queue_fixed_point_flux_veh_per_h", 0);
  out->Number("zone_collapsed_discharge_veh_per_h", 3600.0 * q_drop);
  double peak_demand = 0.0;
  for (double t = 0.0; t <= sim.duration_s; t += 1.0)
    peak_demand = std::max(peak_demand, in.demand(t));
  out->Number("zone_peak_demand_veh_per_h", 3600.0 * peak_demand);
  microsim::ZoneFreeState at_demand;
  const bool free = z.FreeState(peak_demand / sim.lanes, entry, peak, &at_demand);
  if (free) {
    out->Number("zone_free_vehicles_at_peak_demand", at_demand.vehicles);
    out->Number("zone_collapse_margin_vehicles", n_collapse - at_demand.vehicles);
  }
  out->Text("zone_none_state", free ? "free" : "collapses");
  const double served = std::min(peak_demand, sim.lanes * q_free);
  out->Number("zone_buffer_bound_pct", free ? 0.0 : 100.0 * (served / q_drop - 1.0), 4);
  out->Number("zone_buffer_bound_if_collapsed_pct", 100.0 * (served / q_drop - 1.0), 4);
}

}  // namespace

bool IsMicrosimConfig(const io::Config& cfg) {
  return !cfg.root().Has("road") && cfg.root().Has("corridor");
}

io::KeyValueReport AnalyzeMicrosimCorridor(const io::Config& cfg, const std::string& config_name,
                                           double speed_step_mps) {
  const microsim::MicrosimOptions sim = microsim::ParseMicrosimOptions(cfg);
  const MicrosimAction action = ParseMicrosimAction(cfg);
  const control::ControlOptions plan = ParseMicrosimPlan(cfg, sim, action);
  const design::DesignOptions& design = plan.design;
  const double q_drop = control::ParseDroppedDischarge(cfg, design);
  cfg.IgnoreTables({"policy"});
  cfg.CheckAllKeysUsed();

  // The site parameters of the closed loop's guard (microsim_config.h).
  design::ControllabilityInput in = MicrosimSiteInput(sim, design, q_drop);
  in.table_speeds_mps = control::MeterTableSpeeds(in.road, speed_step_mps);
  const design::ControllabilityReport r = design::AnalyzeControllability(in);
  // The planner's design: AVs at the speed that meters (1 - margin) q_cap on the mainline.
  const double design_metered = r.meter_target_veh_per_s;
  const std::optional<double> design_speed = design::MeterSpeed(in.road, in.law, design_metered);
  const double design_at_bottleneck = in.AtBottleneck(design_metered);

  io::KeyValueReport out;
  out.Text("config", config_name);
  out.Text("scenario", "microsim");
  out.Integer("lanes", sim.lanes);
  control::AddMeterLaw(in, r.road_capacity_veh_per_s, &out);
  out.Number("meter_ceiling_veh_per_s", r.meter_ceiling_veh_per_s);
  out.Number("meter_ceiling_speed_mps", r.meter_ceiling_speed_mps);
  out.Number("metered_capacity_veh_per_s", r.metered_capacity_veh_per_s);
  out.Number("dropped_discharge_veh_per_s", r.dropped_discharge_veh_per_s);
  out.Number("capacity_drop_pct", 100.0 * r.capacity_drop_fraction, 4);
  out.Number("through_share", in.through_share);
  out.Number("joining_veh_per_s", in.joining_veh_per_s);
  for (size_t k = 0; k < r.table_speeds_mps.size(); ++k)
    out.Row("meter_table",
            {io::ReportField::Number("meter_speed_mps", r.table_speeds_mps[k]),
             io::ReportField::Number("meter_flow_veh_per_s", r.table_meter_flow_veh_per_s[k]),
             io::ReportField::Number("at_bottleneck_veh_per_s",
                                     in.AtBottleneck(r.table_meter_flow_veh_per_s[k]))});
  control::AddBound(in, r, &out);
  out.Number("best_metered_flow_veh_per_s", r.best_metered_flow_veh_per_s);
  out.Number("design_meter_flow_veh_per_s", design_metered);
  if (design_speed) out.Number("design_meter_speed_mps", *design_speed);
  out.Number("design_at_bottleneck_veh_per_s", design_at_bottleneck);
  out.Number("design_rate_gain_pct", 100.0 * (design_at_bottleneck - q_drop) / q_drop, 4);
  if (design.law.car_following) {
    // One lane (issue 16): the meter is a train of platoons, each at the car-following
    // spacing behind its AV. Inside the zone a platoon drives at the largest fixed point
    // of v = V_BN(1 / (s + v T)) (zone_law.h PlatoonSpeed). At the congested limit the
    // platoon holds the zone broken down, and a broken-down zone passes at most its
    // dropped discharge: then no platoon meter gains throughput, whatever the bound above.
    const double v_p = sim.zone.PlatoonSpeed(design.law.jam_spacing_m, design.law.time_headway_s);
    const bool locks = in.platoon_locks;  // ZoneLaw::PlatoonLocks, as the guard's
    out.Number("zone_platoon_density_at_limit_veh_per_m",
               microsim::ZoneLaw::PlatoonDensity(
                   design.law.jam_spacing_m, design.law.time_headway_s, sim.zone.speed_limit_mps));
    if (sim.zone.kind == microsim::ZoneLawKind::kPiecewiseLinear)
      out.Number("zone_onset_density_veh_per_m", sim.zone.onset_density_veh_per_m);
    out.Number("zone_platoon_speed_mps", v_p);
    out.Integer("zone_platoon_locks", locks ? 1 : 0);
    if (locks) out.Integer("platoon_throughput_bound_pct", 0);
  }
  if (sim.zone.kind == microsim::ZoneLawKind::kIdmEquilibrium) AddIdmZone(sim, in, q_drop, &out);
  control::AddVerdict(r, &out);
  control::AddGuard(plan.guard, &out);
  return out;
}

}  // namespace vsl::closed_loop
