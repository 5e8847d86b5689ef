// The PDE corridor's controllability report (corridor_analysis.h).
#include "envs/corridor_analysis.h"

#include <algorithm>

#include "envs/env_factory.h"
#include "src/control/controllability_report.h"
#include "src/design/controllability.h"
#include "src/model/dynamic_zone.h"

namespace vsl::envs {

io::KeyValueReport AnalyzeEnvCorridor(const io::Config& cfg, const std::string& config_name,
                                      double speed_step_mps) {
  const EnvConfig env = ParseEnvConfig(cfg.root());
  cfg.IgnoreTables(kNonEnvTables);
  cfg.CheckAllKeysUsed();

  const model::ZoneSpec& zone = env.road.zones[env.BottleneckZone()];
  const double rho_max = env.road.rho_max_veh_per_m;
  const design::DesignOptions design = env.PipelineOptions().design;
  auto capacity = [&](double severity) {
    return model::ComputeDynamicZoneCapacity(env.ZoneLawAtSeverity(severity), zone.speed_limit_mps,
                                             rho_max);
  };
  const model::DynamicZoneCapacity nominal = capacity(1.0);

  // The site parameters of the env's guard (env_config.h SiteInput).
  design::ControllabilityInput in = env.SiteInput();
  in.table_speeds_mps = control::MeterTableSpeeds(in.road, speed_step_mps);
  const design::ControllabilityReport r = design::AnalyzeControllability(in);

  io::KeyValueReport out;
  out.Text("config", config_name);
  control::AddMeterLaw(in, r.road_capacity_veh_per_s, &out);
  out.Number("meter_ceiling_veh_per_s", r.meter_ceiling_veh_per_s);
  out.Number("meter_ceiling_speed_mps", r.meter_ceiling_speed_mps);
  out.Number("metered_capacity_veh_per_s", r.metered_capacity_veh_per_s);
  out.Number("metered_density_veh_per_m", nominal.metered_density_veh_per_m);
  out.Number("dropped_discharge_veh_per_s", r.dropped_discharge_veh_per_s);
  out.Number("capacity_drop_pct", 100.0 * r.capacity_drop_fraction, 4);
  for (double s : {env.episode.severity_min, env.episode.severity_max}) {
    const model::DynamicZoneCapacity c = capacity(s);
    out.Row(
        "severity",
        {io::ReportField::Number("severity", s),
         io::ReportField::Number("metered_capacity_veh_per_s", c.metered_capacity_veh_per_s),
         io::ReportField::Number("dropped_discharge_veh_per_s", c.overloaded_discharge_veh_per_s)});
  }
  for (size_t k = 0; k < r.table_speeds_mps.size(); ++k)
    out.Row("meter_table",
            {io::ReportField::Number("meter_speed_mps", r.table_speeds_mps[k]),
             io::ReportField::Number("meter_flow_veh_per_s", r.table_meter_flow_veh_per_s[k])});
  control::AddBound(in, r, &out);
  if (r.best_meter_speed_mps > 0.0) {
    // P5 of buffer_design.h: the stretch holds a stored vehicle at most l_max / u_b.
    const double l_max = std::min(design.max_buffer_length_m, zone.start_m);
    out.Number("max_hold_time_s", l_max / r.best_meter_speed_mps);
  }
  control::AddVerdict(r, &out);
  control::AddGuard(env.PipelineOptions().guard, &out);
  return out;
}

}  // namespace vsl::envs
