// [buffer] design keys; see design_config.h.
#include "src/io/design_config.h"

#include <cstdint>
#include <string>

#include "src/model/input_error.h"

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

void ParseMpcKeys(const ConfigTable& m, planner::MpcOptions* o) {
  planner::MpcOptions& c = *o;
  c.d_max_m = m.GetDouble("d_max_m", c.d_max_m);
  c.v_min_mps = m.GetDouble("v_min_mps", c.v_min_mps);
  c.v_max_mps = m.GetDouble("v_max_mps", c.v_max_mps);
  c.horizon_m = m.GetDouble("horizon_m", c.horizon_m);
  c.time_step_s = m.GetDouble("time_step_s", c.time_step_s);
  c.eta_min_speed_mps = m.GetDouble("eta_min_speed_mps", c.eta_min_speed_mps);
  const int64_t it = m.GetInt("max_iterations", c.max_iterations);
  if (it < 1 || it > 100000)
    m.Fail("max_iterations", "must be an integer in [1, 100000], got " + FormatValue(it));
  c.max_iterations = static_cast<int>(it);
  c.tolerance = m.GetDouble("tolerance", c.tolerance);
  // Here rather than in Validate(), so that the error names the line of the key.
  if (auto bad = c.FirstViolation())
    m.Fail(bad->key, "must be " + bad->rule + ", got " + FormatValue(bad->value));
}

}  // namespace vsl::io
