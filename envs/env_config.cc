// Validation of the environment options (env_config.h).
#include "envs/env_config.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "src/model/dynamic_zone.h"
#include "src/util/input_error.h"

namespace vsl::envs {
namespace {

[[noreturn]] void Bad(const char* table, const char* key, double value, const std::string& what) {
  throw KeyError(std::string(table) + "." + key, "value " + FormatValue(value) + " " + what);
}

bool Finite(double v) { return std::isfinite(v); }

void Positive(const char* table, const char* key, double v) {
  if (!(Finite(v) && v > 0.0)) Bad(table, key, v, "must be finite and > 0");
}
void NonNegative(const char* table, const char* key, double v) {
  if (!(Finite(v) && v >= 0.0)) Bad(table, key, v, "must be finite and >= 0");
}

}  // namespace

int IntegerRatio(double a, double b) {
  if (!(b > 0.0) || !(a >= 0.0) || !Finite(a) || !Finite(b)) return -1;
  const double r = a / b;
  const double k = std::round(r);
  if (std::abs(r - k) > 1e-9 * std::max(1.0, r)) return -1;
  if (k > 1e9) return -1;
  return static_cast<int>(k);
}

// ---------------------------------------------------------------------------------------

void DemandOptions::Validate() const {
  if (times_s.size() != inflow_veh_per_s.size()) {
    throw KeyError("demand.inflow_veh_per_s", "has " + std::to_string(inflow_veh_per_s.size()) +
                                                  " values but demand.times_s has " +
                                                  std::to_string(times_s.size()));
  }
  for (size_t k = 0; k < times_s.size(); ++k) {
    if (!Finite(times_s[k])) Bad("demand", "times_s", times_s[k], "must be finite");
    if (k > 0 && !(times_s[k] > times_s[k - 1])) {
      Bad("demand", "times_s", times_s[k],
          "must be strictly increasing (previous " + FormatValue(times_s[k - 1]) + ")");
    }
    NonNegative("demand", "inflow_veh_per_s", inflow_veh_per_s[k]);
  }
  NonNegative("boundary", "inflow_veh_per_s", constant_veh_per_s);  // [boundary] gives it
  Positive("demand", "level_min", level_min);
  Positive("demand", "level_max", level_max);
  if (level_max < level_min) Bad("demand", "level_max", level_max, "must be >= level_min");
  NonNegative("demand", "time_shift_max_s", time_shift_max_s);
}

double DemandOptions::Rate(double t) const {
  if (times_s.empty()) return constant_veh_per_s;
  if (t <= times_s.front()) return inflow_veh_per_s.front();
  if (t >= times_s.back()) return inflow_veh_per_s.back();
  const size_t k = std::upper_bound(times_s.begin(), times_s.end(), t) - times_s.begin() - 1;
  const double s = (t - times_s[k]) / (times_s[k + 1] - times_s[k]);
  return inflow_veh_per_s[k] + s * (inflow_veh_per_s[k + 1] - inflow_veh_per_s[k]);
}

double DemandOptions::Integral(double a, double b) const {
  if (times_s.empty()) return constant_veh_per_s * (b - a);
  // Trapezoids between the breakpoints inside [a, b]: exact for the piecewise-linear d(t).
  double sum = 0.0;
  double t0 = a, d0 = Rate(a);
  for (double tk : times_s) {
    if (tk <= a) continue;
    if (tk >= b) break;
    const double dk = Rate(tk);
    sum += 0.5 * (d0 + dk) * (tk - t0);
    t0 = tk;
    d0 = dk;
  }
  sum += 0.5 * (d0 + Rate(b)) * (b - t0);
  return sum;
}

void EpisodeOptions::Validate() const {
  Positive("episode", "duration_s", duration_s);
  NonNegative("episode", "initial_density_min_veh_per_m", initial_density_min_veh_per_m);
  NonNegative("episode", "initial_density_max_veh_per_m", initial_density_max_veh_per_m);
  if (initial_density_max_veh_per_m < initial_density_min_veh_per_m)
    Bad("episode", "initial_density_max_veh_per_m", initial_density_max_veh_per_m,
        "must be >= initial_density_min_veh_per_m = " + FormatValue(initial_density_min_veh_per_m));
  NonNegative("episode", "severity_min", severity_min);
  NonNegative("episode", "severity_max", severity_max);
  if (severity_max < severity_min)
    Bad("episode", "severity_max", severity_max,
        "must be >= severity_min = " + FormatValue(severity_min));
  NonNegative("episode", "terminate_on_queue_veh", terminate_on_queue_veh);
}

void StepOptions::Validate() const {
  Positive("control", "interval_s", interval_s);
  Positive("control", "substep_s", substep_s);
  if (IntegerRatio(interval_s, substep_s) < 1)
    Bad("control", "substep_s", substep_s,
        "must divide control.interval_s = " + FormatValue(interval_s) +
            " into an integer number of substeps");
  Positive("control", "grid_step_m", grid_step_m);
  if (!(Finite(cfl) && cfl > 0.0 && cfl <= 1.0)) Bad("control", "cfl", cfl, "must be in (0, 1]");
}

void ObservationOptions::Validate() const {
  if (offsets_m.empty()) throw KeyError("observation.offsets_m", "must not be empty");
  for (size_t k = 0; k < offsets_m.size(); ++k) {
    if (!Finite(offsets_m[k])) Bad("observation", "offsets_m", offsets_m[k], "must be finite");
    if (k > 0 && !(offsets_m[k] > offsets_m[k - 1]))
      Bad("observation", "offsets_m", offsets_m[k],
          "must be strictly increasing (element " + std::to_string(k) + ", previous " +
              FormatValue(offsets_m[k - 1]) + ")");
  }
  Positive("observation", "segment_length_m", segment_length_m);
  NonNegative("observation", "latency_s", latency_s);
  NonNegative("observation", "noise_std_mps", noise_std_mps);
  if (!(day_start_s >= 0.0 && day_start_s < 86400.0))
    Bad("observation", "day_start_s", day_start_s, "must lie in [0, 86400) s");
  if (predictor.empty()) throw KeyError("observation.predictor", "must be \"none\" or a file path");
  memory.Validate("observation");
  if (!(std::isfinite(gap_noise_rel) && gap_noise_rel >= 0.0 && gap_noise_rel <= 1.0))
    Bad("observation", "gap_noise_rel", gap_noise_rel, "must lie in [0, 1]");
  if (density_channel && !pings)
    Bad("observation", "density_channel", 1.0, "needs observation.pings = true (gaps are pings)");
}

std::optional<double> ActionOptions::OffAbove() const {
  if (off_band_veh_per_m > 0.0) return rho_b_max_veh_per_m;
  return std::nullopt;
}

void ActionOptions::Validate(double rho_max) const {
  if (!(std::isfinite(off_band_veh_per_m) &&
        (off_band_veh_per_m == 0.0 || off_band_veh_per_m >= 1e-6)))
    Bad("action", "off_band_veh_per_m", off_band_veh_per_m,
        "must be 0 (no \"off\" action) or finite and >= 1e-6");
  Positive("action", "rho_b_min_veh_per_m", rho_b_min_veh_per_m);
  Positive("action", "rho_b_max_veh_per_m", rho_b_max_veh_per_m);
  if (!(rho_b_max_veh_per_m > rho_b_min_veh_per_m))
    Bad("action", "rho_b_max_veh_per_m", rho_b_max_veh_per_m,
        "must be > action.rho_b_min_veh_per_m = " + FormatValue(rho_b_min_veh_per_m));
  if (!(rho_b_max_veh_per_m < rho_max))
    Bad("action", "rho_b_max_veh_per_m", rho_b_max_veh_per_m,
        "must be < road.rho_max_veh_per_m = " + FormatValue(rho_max));
}

void RewardOptions::Validate() const { Positive("reward", "scale", scale); }

void AvOptions::Validate() const {
  if (!(Finite(penetration) && penetration >= 0.0 && penetration <= 1.0))
    Bad("av", "penetration", penetration, "must be in [0, 1]");
  if (!(Finite(alpha) && alpha > 0.0 && alpha < 1.0))
    Bad("av", "alpha", alpha, "must be in (0, 1)");
  if (!passing && law != model::AvLaw::kCarFollowing)
    throw KeyError("av.passing",
                   "false needs av.law = \"car_following\" (one lane: nobody passes an AV); "
                   "with the alpha law traffic passes the AVs");
  if (law == model::AvLaw::kCarFollowing) {
    Positive("av", "jam_spacing_m", jam_spacing_m);
    Positive("av", "time_headway_s", time_headway_s);
  }
}

size_t EnvConfig::ObservationRowWidth() const {
  return observation.offsets_m.size() * (observation.density_channel ? 2 : 1) +
         (pipeline.zone_inputs.enabled ? control::kZoneInputs : 0);
}

int EnvConfig::BottleneckZone() const {
  for (size_t z = 0; z < road.zones.size(); ++z)
    if (road.zones[z].dynamic) return static_cast<int>(z);
  return -1;
}

design::GreenshieldsFd EnvConfig::RoadFd() const {
  design::GreenshieldsFd fd;
  fd.gamma_mps = road.speed_limit_mps;
  fd.rho_max_veh_per_m = road.rho_max_veh_per_m;
  return fd;
}

model::DynamicZoneLaw EnvConfig::ZoneLawAtSeverity(double severity) const {
  const model::ZoneSpec& z = road.zones[BottleneckZone()];
  return model::ScaleZoneDrop(z.law, z.speed_limit_mps, severity);
}

control::ControlOptions EnvConfig::PipelineOptions() const {
  control::ControlOptions o = pipeline;
  o.start_m = 0.0;
  o.end_m = road.length_m;
  o.grid_step_m = std::min(control.grid_step_m, road.length_m);
  o.lane_nums = {1};
  if (fd_from_road) o.design.fd = RoadFd();
  o.design.law.alpha = av.alpha;
  o.design.law.car_following = av.law == model::AvLaw::kCarFollowing;
  o.design.law.jam_spacing_m = av.jam_spacing_m;
  o.design.law.time_headway_s = av.time_headway_s;
  const int z = BottleneckZone();
  if (o.design.metered_capacity_veh_per_s == 0.0 && z >= 0) {
    o.design.metered_capacity_veh_per_s =
        model::ComputeDynamicZoneCapacity(ZoneLawAtSeverity(episode.severity_min),
                                          road.zones[z].speed_limit_mps, road.rho_max_veh_per_m)
            .metered_capacity_veh_per_s;
  }
  if (o.guard.enabled) o.guard.site = SiteInput();
  // The density channel (issue 27): the env's AVs report gaps, the pipeline fuses them.
  if (observation.density_channel) o.density_channel = true;
  // The zone inputs (planner.zone_inputs): the road's own bottleneck zone with its law at
  // severity 1, the calibrated law the planner holds (never the episode's draw).
  if (o.zone_inputs.enabled && z >= 0) {
    o.zone_inputs.zone = road.zones[z];
    o.zone_inputs.zone.law = ZoneLawAtSeverity(1.0);
  }
  return o;
}

design::ControllabilityInput EnvConfig::SiteInput() const {
  const int z = BottleneckZone();
  if (z < 0)
    throw KeyError("road.zone", "the guard and vsl analyze need a dynamic bottleneck zone");
  const model::ZoneSpec& zone = road.zones[z];
  const model::DynamicZoneCapacity nominal = model::ComputeDynamicZoneCapacity(
      ZoneLawAtSeverity(1.0), zone.speed_limit_mps, road.rho_max_veh_per_m);
  const design::DesignOptions& d = pipeline.design;
  design::ControllabilityInput in;
  in.road = RoadFd();
  in.law.alpha = av.alpha;  // the design's law is the env's [av] law (PipelineOptions)
  in.law.car_following = av.law == model::AvLaw::kCarFollowing;
  in.law.jam_spacing_m = av.jam_spacing_m;
  in.law.time_headway_s = av.time_headway_s;
  in.metered_capacity_veh_per_s = nominal.metered_capacity_veh_per_s;
  in.dropped_discharge_veh_per_s = nominal.overloaded_discharge_veh_per_s;
  in.min_speed_mps = d.min_target_speed_mps;
  in.margin = d.release_margin;
  const DemandOptions& dem = demand;
  in.demand = [dem](double t) {
    return dem.times_s.empty() ? dem.constant_veh_per_s : dem.Rate(t);
  };
  in.duration_s = episode.duration_s;
  return in;
}

int EnvConfig::MaxEpisodeSteps() const {
  return IntegerRatio(episode.duration_s, control.interval_s);
}
int EnvConfig::LatencySteps() const {
  return IntegerRatio(observation.latency_s, control.interval_s);
}
int EnvConfig::SubstepsPerInterval() const {
  return IntegerRatio(control.interval_s, control.substep_s);
}

void EnvConfig::Validate() const {
  road.Validate();
  if (road.upstream != model::UpstreamBoundary::kInflow)
    throw KeyError("boundary.upstream",
                   "must be \"inflow\": the environment drives the road with [demand]");
  const int z = BottleneckZone();
  if (z < 0)
    throw KeyError("road.zone",
                   "the environment needs a dynamic bottleneck zone ([[road.zone]] "
                   "with dynamic = true)");
  demand.Validate();
  episode.Validate();
  control.Validate();
  observation.Validate();
  action.Validate(road.rho_max_veh_per_m);
  av.Validate();
  reward.Validate();
  if (pipeline.zone_inputs.enabled && !observation.pings)
    Bad("planner", "zone_inputs", 1.0,
        "needs observation.pings = true (the zone's estimate reads the AVs' pings)");
  if (observation.zone_source != ZoneSource::kPings && !pipeline.zone_inputs.enabled)
    throw KeyError("observation.zone_source",
                   "an oracle needs planner.zone_inputs = true (it replaces the zone inputs' "
                   "values)");
  const control::ControlOptions p = PipelineOptions();
  p.Validate();
  if (p.max_snapshot_age_s > 0.0 && observation.latency_s > p.max_snapshot_age_s)
    Bad("observation", "latency_s", observation.latency_s,
        "exceeds planner.max_snapshot_age_s = " + FormatValue(p.max_snapshot_age_s) +
            ": every snapshot would be stale");
  if (MaxEpisodeSteps() < 1)
    Bad("episode", "duration_s", episode.duration_s,
        "must be a positive multiple of control.interval_s = " + FormatValue(control.interval_s));
  if (LatencySteps() < 0)
    Bad("observation", "latency_s", observation.latency_s,
        "must be a multiple of control.interval_s = " + FormatValue(control.interval_s));
  if (episode.initial_density_max_veh_per_m > road.rho_max_veh_per_m)
    Bad("episode", "initial_density_max_veh_per_m", episode.initial_density_max_veh_per_m,
        "must be <= road.rho_max_veh_per_m = " + FormatValue(road.rho_max_veh_per_m));
  const model::ZoneSpec& zs = road.zones[z];
  const double drop = zs.speed_limit_mps - model::DynamicZoneMinSpeed(zs.law);
  if (!(zs.speed_limit_mps - episode.severity_max * drop > 0.0))
    Bad("episode", "severity_max", episode.severity_max,
        "would drive the zone's congested speed limit to <= 0 (speed drop " + FormatValue(drop) +
            " m/s of a " + FormatValue(zs.speed_limit_mps) + " m/s limit)");
}

}  // namespace vsl::envs
