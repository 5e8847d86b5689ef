#include "src/tse/tse_config.h"

#include <string>

#include "src/util/input_error.h"

namespace vsl::tse {

DatasetOptions ParseDatasetOptions(const std::optional<io::ConfigTable>& tse) {
  DatasetOptions o;
  std::optional<io::ConfigTable> t;
  if (tse) t = tse->GetTable("data");
  if (!t) {
    o.Validate();
    return o;
  }
  o.history_steps = t->GetInt32("history_steps", o.history_steps);
  o.step_s = t->GetDouble("step_s", o.step_s);
  o.horizon_s = t->GetDouble("horizon_s", o.horizon_s);
  o.demand_level_min = t->GetDouble("demand_level_min", o.demand_level_min);
  o.demand_level_max = t->GetDouble("demand_level_max", o.demand_level_max);
  o.demand_shift_max_s = t->GetDouble("demand_shift_max_s", o.demand_shift_max_s);
  o.severity_min = t->GetDouble("severity_min", o.severity_min);
  o.severity_max = t->GetDouble("severity_max", o.severity_max);
  o.bottleneck_shift_max_m = t->GetDouble("bottleneck_shift_max_m", o.bottleneck_shift_max_m);
  o.initial_density_min_veh_per_m =
      t->GetDouble("initial_density_min_veh_per_m", o.initial_density_min_veh_per_m);
  o.initial_density_max_veh_per_m =
      t->GetDouble("initial_density_max_veh_per_m", o.initial_density_max_veh_per_m);
  o.incidents_max = t->GetInt32("incidents_max", o.incidents_max);
  o.incident_length_m = t->GetDouble("incident_length_m", o.incident_length_m);
  o.incident_speed_min_mps = t->GetDouble("incident_speed_min_mps", o.incident_speed_min_mps);
  o.incident_speed_max_mps = t->GetDouble("incident_speed_max_mps", o.incident_speed_max_mps);
  o.incident_duration_min_s = t->GetDouble("incident_duration_min_s", o.incident_duration_min_s);
  o.incident_duration_max_s = t->GetDouble("incident_duration_max_s", o.incident_duration_max_s);
  o.slowdowns_max = t->GetInt32("slowdowns_max", o.slowdowns_max);
  o.slowdown_speed_min_mps = t->GetDouble("slowdown_speed_min_mps", o.slowdown_speed_min_mps);
  o.slowdown_speed_max_mps = t->GetDouble("slowdown_speed_max_mps", o.slowdown_speed_max_mps);
  o.slowdown_alpha_min = t->GetDouble("slowdown_alpha_min", o.slowdown_alpha_min);
  o.slowdown_alpha_max = t->GetDouble("slowdown_alpha_max", o.slowdown_alpha_max);
  o.slowdown_duration_min_s = t->GetDouble("slowdown_duration_min_s", o.slowdown_duration_min_s);
  o.slowdown_duration_max_s = t->GetDouble("slowdown_duration_max_s", o.slowdown_duration_max_s);
  o.noise_std_mps = t->GetDouble("noise_std_mps", o.noise_std_mps);
  o.env_days_fraction = t->GetDouble("env_days_fraction", o.env_days_fraction);
  o.env_controller = t->GetString("env_controller", o.env_controller);
  o.env_policy = t->GetString("env_policy", o.env_policy);
  io::WithKeyLocations(t->config(), [&] { o.Validate("tse.data"); });
  return o;
}

FillOptions ParseFillOptions(const std::optional<io::ConfigTable>& tse) {
  FillOptions o;
  std::optional<io::ConfigTable> t;
  if (tse) t = tse->GetTable("fill");
  if (!t) return o;
  o.max_match_distance_m = t->GetDouble("max_match_distance_m", o.max_match_distance_m);
  o.new_frontier_speed_mps = t->GetDouble("new_frontier_speed_mps", o.new_frontier_speed_mps);
  const std::string vanish = t->GetString("vanish", "hold");
  if (vanish == "hold") {
    o.vanish = VanishMode::kHold;
  } else if (vanish == "dissolve") {
    o.vanish = VanishMode::kDissolve;
  } else {
    t->Fail("vanish", "unknown value \"" + vanish + "\" (expected \"hold\" or \"dissolve\")");
  }
  io::WithKeyLocations(t->config(), [&] { o.Validate("tse.fill"); });
  return o;
}

}  // namespace vsl::tse
