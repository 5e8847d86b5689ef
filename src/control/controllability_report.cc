// Report fields of the controllability bound (controllability_report.h).
#include "src/control/controllability_report.h"

#include <cmath>

#include "src/util/input_error.h"

namespace vsl::control {

void AddMeterLaw(const design::ControllabilityInput& in, double road_capacity,
                 io::KeyValueReport* out) {
  out->Number("road_capacity_veh_per_s", road_capacity);
  if (in.law.car_following) {
    out->Text("av_law", "car_following");
    out->Number("jam_spacing_m", in.law.jam_spacing_m);
    out->Number("time_headway_s", in.law.time_headway_s);
  } else {
    out->Text("av_law", "alpha");
    out->Number("alpha", in.law.alpha);
  }
}

void AddBound(const design::ControllabilityInput& in, const design::ControllabilityReport& r,
              io::KeyValueReport* out) {
  out->Number("min_target_speed_mps", in.min_speed_mps);
  out->Number("release_margin", in.margin);
  out->Number("meter_target_veh_per_s", r.meter_target_veh_per_s);
  out->Number("best_meter_flow_veh_per_s", r.best_meter_flow_veh_per_s);
  out->Number("best_meter_speed_mps", r.best_meter_speed_mps);
  out->Add(io::ReportField::Pair("useful_speed_range_mps", r.useful_speed_lo_mps,
                                 r.useful_speed_hi_mps));
  out->Number("rate_gain_bound_veh_per_s", r.rate_gain_bound_veh_per_s);
  out->Number("rate_gain_bound_pct", r.rate_gain_bound_pct, 4);
  out->Number("peak_demand_veh_per_s", r.peak_demand_veh_per_s);
  out->Number("excess_volume_veh", r.excess_volume_veh);
  out->Number("point_queue_none_served_veh", r.none_served_veh);
  out->Number("point_queue_meter_served_veh", r.meter_served_veh);
  out->Number("throughput_gain_bound_pct", r.throughput_gain_bound_pct, 4);
}

void AddVerdict(const design::ControllabilityReport& r, io::KeyValueReport* out) {
  out->Integer("controllable", r.controllable ? 1 : 0);
  if (!r.controllable) out->Text("reason", r.reason);
}

std::vector<double> MeterTableSpeeds(const design::GreenshieldsFd& road, double step_mps) {
  if (!(step_mps > 0.0) || !std::isfinite(step_mps))
    throw InputError("--speed-step must be > 0, got " + FormatValue(step_mps));
  std::vector<double> w;
  for (double v = 0.0; v < road.gamma_mps; v += step_mps) w.push_back(v);
  return w;
}

void AddGuard(const GuardOptions& guard, io::KeyValueReport* out) {
  if (!guard.enabled) return;
  const design::SiteBound b = design::SiteGainBound(guard.site);
  out->Integer("guard_enabled", 1);
  out->Number("guard_best_meter_flow_veh_per_s", b.best_meter_flow_veh_per_s, 9);
  out->Number("guard_rate_gain_veh_per_s", b.rate_gain_veh_per_s, 9);
  out->Number("guard_rate_gain_pct", b.rate_gain_pct, 4);
  out->Integer("guard_platoon_locks", b.platoon_locks ? 1 : 0);
  out->Integer("guard_open", b.positive() ? 1 : 0);
}

}  // namespace vsl::control
