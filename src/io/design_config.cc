// [buffer] design keys; see design_config.h.
#include "src/io/design_config.h"

#include <string>

namespace vsl::io {

void ParseDesignKeys(const ConfigTable& t, design::DesignOptions* d) {
  const std::string mode = t.GetString("mode", design::BufferModeName(d->mode));
  if (mode == "paper") {
    d->mode = design::BufferMode::kPaper;
  } else if (mode == "preventive") {
    d->mode = design::BufferMode::kPreventive;
  } else {
    t.Fail("mode", "unknown value \"" + mode + "\" (expected one of \"paper\", \"preventive\")");
  }
  d->queue_density_veh_per_m = t.GetDouble("queue_density_veh_per_m", d->queue_density_veh_per_m);
  d->decel_mps2 = t.GetDouble("decel_mps2", d->decel_mps2);
  d->max_buffer_length_m = t.GetDouble("max_buffer_length_m", d->max_buffer_length_m);
  d->min_target_speed_mps = t.GetDouble("min_target_speed_mps", d->min_target_speed_mps);
  d->solver_tolerance_m = t.GetDouble("solver_tolerance_m", d->solver_tolerance_m);
  d->metered_capacity_veh_per_s =
      t.GetDouble("metered_capacity_veh_per_s", d->metered_capacity_veh_per_s);
  d->release_margin = t.GetDouble("release_margin", d->release_margin);
  d->min_excess_veh = t.GetDouble("min_excess_veh", d->min_excess_veh);
  d->hold_time_s = t.GetDouble("hold_time_s", d->hold_time_s);
  d->lookahead_m = t.GetDouble("lookahead_m", d->lookahead_m);
}

}  // namespace vsl::io
