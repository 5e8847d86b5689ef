#include "src/tse/tse_config.h"

#include <string>

#include "src/model/input_error.h"

namespace vsl::tse {
namespace {

int GetInt32(const io::ConfigTable& t, const char* key, int def) {
  const int64_t v = t.GetInt(key, def);
  if (v < -1000000 || v > 1000000) t.Fail(key, "value out of range");
  return static_cast<int>(v);
}

// Runs validate(); an InputError "<prefix>.<key> ..." becomes the config's
// "<file>:<line>: key '<prefix>.<key>': ..." through t.Fail.
template <typename F>
void ValidateIn(const io::ConfigTable& t, const std::string& prefix, F&& validate) {
  try {
    validate();
  } catch (const InputError& e) {
    const std::string msg = e.what();
    if (msg.compare(0, prefix.size() + 1, prefix + ".") == 0) {
      const std::size_t end = msg.find(' ', prefix.size() + 1);
      const std::string key = msg.substr(prefix.size() + 1, end - prefix.size() - 1);
      if (t.Has(key)) t.Fail(key, msg.substr(end + 1));
    }
    throw;
  }
}

}  // namespace

DatasetOptions ParseDatasetOptions(const std::optional<io::ConfigTable>& tse) {
  DatasetOptions o;
  std::optional<io::ConfigTable> t;
  if (tse) t = tse->GetTable("data");
  if (!t) {
    o.Validate();
    return o;
  }
  o.history_steps = GetInt32(*t, "history_steps", o.history_steps);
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
  o.incidents_max = GetInt32(*t, "incidents_max", o.incidents_max);
  o.incident_length_m = t->GetDouble("incident_length_m", o.incident_length_m);
  o.incident_speed_min_mps = t->GetDouble("incident_speed_min_mps", o.incident_speed_min_mps);
  o.incident_speed_max_mps = t->GetDouble("incident_speed_max_mps", o.incident_speed_max_mps);
  o.incident_duration_min_s = t->GetDouble("incident_duration_min_s", o.incident_duration_min_s);
  o.incident_duration_max_s = t->GetDouble("incident_duration_max_s", o.incident_duration_max_s);
  o.slowdowns_max = GetInt32(*t, "slowdowns_max", o.slowdowns_max);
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
  ValidateIn(*t, "tse.data", [&] { o.Validate("tse.data"); });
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
  ValidateIn(*t, "tse.fill", [&] { o.Validate("tse.fill"); });
  return o;
}

}  // namespace vsl::tse
