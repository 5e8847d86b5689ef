// The SUMO corridor's controllability report (microsim_analysis.h).
#include "src/closed_loop/microsim_analysis.h"

#include <algorithm>
#include <optional>

#include "src/control/control_options.h"
// design::AnalyzeControllability comes with the control floor's report (closed_loop sees
// control, not design: tests/tools/layering_test.cc).
#include "src/control/controllability_report.h"
#include "src/microsim/scenario.h"
#include "src/microsim/zone_law.h"

namespace vsl::closed_loop {

bool IsMicrosimConfig(const io::Config& cfg) {
  return !cfg.root().Has("road") && cfg.root().Has("corridor");
}

io::KeyValueReport AnalyzeMicrosimCorridor(const io::Config& cfg, const std::string& config_name,
                                           double speed_step_mps) {
  const microsim::MicrosimOptions sim = microsim::ParseMicrosimOptions(cfg);
  const control::ControlOptions plan = control::ParseControlOptions(cfg);
  const auto analysis = cfg.root().GetTable("analysis");
  if (!analysis)
    cfg.root().Fail("analysis",
                    "missing required table [analysis] (dropped_discharge_veh_per_s: the zone's "
                    "discharge once broken down, as `vsl calibrate` measures it)");
  const double q_drop = analysis->CheckRangeOpen(
      "dropped_discharge_veh_per_s", analysis->GetDouble("dropped_discharge_veh_per_s"), 0.0, 1e3);
  cfg.IgnoreTables({"policy", "action"});
  cfg.CheckAllKeysUsed();
  const design::DesignOptions& design = plan.design;
  if (q_drop > design.metered_capacity_veh_per_s)
    analysis->Fail("dropped_discharge_veh_per_s",
                   "the dropped discharge " + std::to_string(q_drop) +
                       " veh/s exceeds buffer.metered_capacity_veh_per_s " +
                       std::to_string(design.metered_capacity_veh_per_s));

  design::ControllabilityInput in;
  in.road = design.fd;
  in.law = design.law;
  in.metered_capacity_veh_per_s = design.metered_capacity_veh_per_s;
  in.dropped_discharge_veh_per_s = q_drop;
  in.min_speed_mps = design.min_target_speed_mps;
  in.margin = design.release_margin;
  in.duration_s = sim.duration_s;
  const bool ramps = sim.ramps.enabled;
  // The on-ramp flow the meter can count on: its smallest value over the run (the knots
  // and the run's ends; it is linear in between).
  double on_min = 0.0;
  if (ramps) {
    on_min = sim.ramps.OnFlowAt(sim.demand.times_s, 0.0);
    on_min = std::min(on_min, sim.ramps.OnFlowAt(sim.demand.times_s, sim.duration_s));
    for (double t : sim.demand.times_s)
      if (t >= 0.0 && t <= sim.duration_s)
        on_min = std::min(on_min, sim.ramps.OnFlowAt(sim.demand.times_s, t));
    on_min /= 3600.0;
    in.through_share = 1.0 - sim.ramps.off_share;
    in.joining_veh_per_s = on_min;
  }
  in.demand = [&sim, ramps](double t) {
    const double main = sim.demand.FlowAt(t) / 3600.0;
    if (!ramps) return main;
    return (1.0 - sim.ramps.off_share) * main + sim.ramps.OnFlowAt(sim.demand.times_s, t) / 3600.0;
  };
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
    const bool locks = !(v_p > sim.zone.congested_speed_limit_mps);
    out.Number("zone_platoon_density_at_limit_veh_per_m",
               microsim::ZoneLaw::PlatoonDensity(
                   design.law.jam_spacing_m, design.law.time_headway_s, sim.zone.speed_limit_mps));
    out.Number("zone_onset_density_veh_per_m", sim.zone.onset_density_veh_per_m);
    out.Number("zone_platoon_speed_mps", v_p);
    out.Integer("zone_platoon_locks", locks ? 1 : 0);
    if (locks) out.Integer("platoon_throughput_bound_pct", 0);
  }
  control::AddVerdict(r, &out);
  return out;
}

}  // namespace vsl::closed_loop
