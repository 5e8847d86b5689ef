#include "src/tse/tse_config.h"

#include <string>

#include "src/io/config_fields.h"
#include "src/util/input_error.h"

namespace vsl::tse {

namespace {

// [tse.data]'s and [tse.fill]'s keys, bound to their fields (src/io/config_fields.h); the
// bounds are DatasetOptions::Validate and FillOptions::Validate.
struct DataKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("history_steps", o.history_steps);
    f("step_s", o.step_s);
    f("horizon_s", o.horizon_s);
    f("demand_level_min", o.demand_level_min);
    f("demand_level_max", o.demand_level_max);
    f("demand_shift_max_s", o.demand_shift_max_s);
    f("severity_min", o.severity_min);
    f("severity_max", o.severity_max);
    f("bottleneck_shift_max_m", o.bottleneck_shift_max_m);
    f("initial_density_min_veh_per_m", o.initial_density_min_veh_per_m);
    f("initial_density_max_veh_per_m", o.initial_density_max_veh_per_m);
    f("incidents_max", o.incidents_max);
    f("incident_length_m", o.incident_length_m);
    f("incident_speed_min_mps", o.incident_speed_min_mps);
    f("incident_speed_max_mps", o.incident_speed_max_mps);
    f("incident_duration_min_s", o.incident_duration_min_s);
    f("incident_duration_max_s", o.incident_duration_max_s);
    f("slowdowns_max", o.slowdowns_max);
    f("slowdown_speed_min_mps", o.slowdown_speed_min_mps);
    f("slowdown_speed_max_mps", o.slowdown_speed_max_mps);
    f("slowdown_alpha_min", o.slowdown_alpha_min);
    f("slowdown_alpha_max", o.slowdown_alpha_max);
    f("slowdown_duration_min_s", o.slowdown_duration_min_s);
    f("slowdown_duration_max_s", o.slowdown_duration_max_s);
    f("noise_std_mps", o.noise_std_mps);
    f("env_days_fraction", o.env_days_fraction);
    f("env_controller", o.env_controller);
    f("env_policy", o.env_policy);
  }
};

// vanish: "hold" (default) | "dissolve", in the message's wording of its first parser.
VanishMode ReadVanish(const io::ConfigTable& t, const char* key, VanishMode) {
  const std::string vanish = t.GetString(key, "hold");
  if (vanish == "hold") return VanishMode::kHold;
  if (vanish == "dissolve") return VanishMode::kDissolve;
  t.Fail(key, "unknown value \"" + vanish + "\" (expected \"hold\" or \"dissolve\")");
}

struct FillKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("max_match_distance_m", o.max_match_distance_m);
    f("new_frontier_speed_mps", o.new_frontier_speed_mps);
    f.Parsed("vanish", o.vanish, ReadVanish);
  }
};

}  // namespace

DatasetOptions ParseDatasetOptions(const std::optional<io::ConfigTable>& tse) {
  DatasetOptions o;
  std::optional<io::ConfigTable> t;
  if (tse) t = tse->GetTable("data");
  if (!t) {
    o.Validate();
    return o;
  }
  io::ReadFields(*t, o, DataKeys{});
  io::WithKeyLocations(t->config(), [&] { o.Validate("tse.data"); });
  return o;
}

FillOptions ParseFillOptions(const std::optional<io::ConfigTable>& tse) {
  FillOptions o;
  std::optional<io::ConfigTable> t;
  if (tse) t = tse->GetTable("fill");
  if (!t) return o;
  io::ReadFields(*t, o, FillKeys{});
  io::WithKeyLocations(t->config(), [&] { o.Validate("tse.fill"); });
  return o;
}

}  // namespace vsl::tse
