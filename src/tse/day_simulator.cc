#include "src/tse/day_simulator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "src/model/dynamic_zone.h"
#include "src/model/flux.h"
#include "src/model/grid_util.h"
#include "src/model/segment_measurement.h"
#include "src/model/time_stepper.h"
#include "src/util/input_error.h"
#include "src/util/random.h"

namespace vsl::tse {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

double Uniform(std::mt19937_64& g, double a, double b) { return UniformIn(g, a, b); }
int UniformInt(std::mt19937_64& g, int lo, int hi) {  // inclusive
  return lo + static_cast<int>(std::floor(Uniform(g, 0.0, 1.0) * (hi - lo + 1)));
}

[[noreturn]] void Bad(const std::string& prefix, const char* key, double value, const char* rule) {
  FailOption(prefix, key, value, rule);
}

}  // namespace

double DemandCurve::Rate(double t) const {
  if (times_s.empty()) return constant_veh_per_s;
  if (t <= times_s.front()) return inflow_veh_per_s.front();
  if (t >= times_s.back()) return inflow_veh_per_s.back();
  const std::size_t k = static_cast<std::size_t>(
                            std::upper_bound(times_s.begin(), times_s.end(), t) - times_s.begin()) -
                        1;
  const double w = (t - times_s[k]) / (times_s[k + 1] - times_s[k]);
  return (1.0 - w) * inflow_veh_per_s[k] + w * inflow_veh_per_s[k + 1];
}

double DemandCurve::Integral(double a, double b) const {
  if (!(b > a)) return 0.0;
  if (times_s.empty()) return constant_veh_per_s * (b - a);
  // Linear between breakpoints: the trapezoid rule is exact on each piece.
  std::vector<double> pts = {a};
  for (double t : times_s)
    if (t > a && t < b) pts.push_back(t);
  pts.push_back(b);
  double s = 0.0;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i)
    s += 0.5 * (Rate(pts[i]) + Rate(pts[i + 1])) * (pts[i + 1] - pts[i]);
  return s;
}

void DatasetOptions::Validate(const std::string& p) const {
  auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (history_steps < 1 || history_steps > 120)
    Bad(p, "history_steps", history_steps, "in [1, 120]");
  if (!pos(step_s)) Bad(p, "step_s", step_s, "finite and > 0");
  if (!pos(horizon_s)) Bad(p, "horizon_s", horizon_s, "finite and > 0");
  const double r = horizon_s / step_s;
  if (std::abs(r - std::round(r)) > 1e-9 * r)
    Bad(p, "horizon_s", horizon_s, "a multiple of step_s");
  auto range = [&](const char* lo_key, double lo, const char* hi_key, double hi, bool positive) {
    if (!(positive ? pos(lo) : nonneg(lo))) Bad(p, lo_key, lo, positive ? "> 0" : ">= 0");
    if (!(std::isfinite(hi) && hi >= lo)) Bad(p, hi_key, hi, ">= its _min");
  };
  range("demand_level_min", demand_level_min, "demand_level_max", demand_level_max, true);
  if (!nonneg(demand_shift_max_s)) Bad(p, "demand_shift_max_s", demand_shift_max_s, ">= 0");
  range("severity_min", severity_min, "severity_max", severity_max, false);
  if (!nonneg(bottleneck_shift_max_m))
    Bad(p, "bottleneck_shift_max_m", bottleneck_shift_max_m, ">= 0");
  range("initial_density_min_veh_per_m", initial_density_min_veh_per_m,
        "initial_density_max_veh_per_m", initial_density_max_veh_per_m, false);
  if (incidents_max < 0 || incidents_max > 100)
    Bad(p, "incidents_max", incidents_max, "in [0, 100]");
  if (!pos(incident_length_m)) Bad(p, "incident_length_m", incident_length_m, "> 0");
  range("incident_speed_min_mps", incident_speed_min_mps, "incident_speed_max_mps",
        incident_speed_max_mps, true);
  range("incident_duration_min_s", incident_duration_min_s, "incident_duration_max_s",
        incident_duration_max_s, true);
  if (slowdowns_max < 0 || slowdowns_max > 100)
    Bad(p, "slowdowns_max", slowdowns_max, "in [0, 100]");
  range("slowdown_speed_min_mps", slowdown_speed_min_mps, "slowdown_speed_max_mps",
        slowdown_speed_max_mps, true);
  range("slowdown_alpha_min", slowdown_alpha_min, "slowdown_alpha_max", slowdown_alpha_max, true);
  if (!(slowdown_alpha_max < 1.0)) Bad(p, "slowdown_alpha_max", slowdown_alpha_max, "< 1");
  range("slowdown_duration_min_s", slowdown_duration_min_s, "slowdown_duration_max_s",
        slowdown_duration_max_s, true);
  if (!nonneg(noise_std_mps)) Bad(p, "noise_std_mps", noise_std_mps, ">= 0");
  if (!(env_days_fraction >= 0.0 && env_days_fraction <= 1.0))
    Bad(p, "env_days_fraction", env_days_fraction, "in [0, 1]");
  if (env_controller != "constant" && env_controller != "policy")
    throw KeyError(p + ".env_controller",
                   "must be \"constant\" or \"policy\", got \"" + env_controller + "\"");
  if (env_controller == "policy" && env_days_fraction > 0.0 && env_policy.empty())
    throw KeyError(p + ".env_policy",
                   "must be a policy file when env_controller = \"policy\", got \"\"");
}

bool IsEnvDay(double f, int k) { return std::floor((k + 1) * f + 1e-9) > std::floor(k * f + 1e-9); }

std::vector<double> SegmentCentres(const DayBase& base) {
  return model::Centres(model::SegmentEdges(base.road.length_m, base.segment_length_m));
}

DaySeries SimulateDay(const DayBase& base, const DatasetOptions& o, uint64_t seed, int32_t day,
                      DayDraw* draw_out) {
  std::mt19937_64 g(seed + static_cast<uint64_t>(day));
  DayDraw dr;
  dr.demand_level = Uniform(g, o.demand_level_min, o.demand_level_max);
  dr.demand_shift_s = Uniform(g, -o.demand_shift_max_s, o.demand_shift_max_s);
  dr.severity = Uniform(g, o.severity_min, o.severity_max);
  dr.initial_density_veh_per_m =
      Uniform(g, o.initial_density_min_veh_per_m, o.initial_density_max_veh_per_m);
  const double dx = base.road.length_m / base.road.cells;
  double zs = 0.0, ze = 0.0;
  if (base.bottleneck_zone >= 0) {
    const model::ZoneSpec& z = base.road.zones[base.bottleneck_zone];
    // Whole cells, and the zone stays at least one segment inside the road.
    double shift =
        dx * std::round(Uniform(g, -o.bottleneck_shift_max_m, o.bottleneck_shift_max_m) / dx);
    const double lo = base.segment_length_m - z.start_m;
    const double hi = base.road.length_m - base.segment_length_m - z.end_m;
    shift = std::clamp(shift, std::min(lo, 0.0), std::max(hi, 0.0));
    dr.zone_shift_m = shift;
    zs = z.start_m + shift;
    ze = z.end_m + shift;
  }
  const int cells = base.road.cells;
  const int inc_cells = std::max(1, static_cast<int>(std::round(o.incident_length_m / dx)));
  const int n_inc = UniformInt(g, 0, o.incidents_max);
  for (int k = 0; k < n_inc; ++k) {
    DayDraw::Incident inc;
    inc.speed_mps = Uniform(g, o.incident_speed_min_mps, o.incident_speed_max_mps);
    const double dur = Uniform(g, o.incident_duration_min_s, o.incident_duration_max_s);
    inc.start_s = Uniform(g, 0.0, std::max(0.0, base.duration_s - dur));
    inc.end_s = inc.start_s + dur;
    // Off the bottleneck zone (whose speed the zone law rewrites every step) and clear of
    // both road ends (the inflow boundary and the open end).
    bool placed = false;
    for (int attempt = 0; attempt < 20 && !placed; ++attempt) {
      const double x = Uniform(g, 0.1 * base.road.length_m, 0.95 * base.road.length_m);
      inc.first_cell = std::clamp(static_cast<int>(x / dx), 1, cells - 1 - inc_cells);
      inc.last_cell = inc.first_cell + inc_cells;
      const double a = inc.first_cell * dx, b = inc.last_cell * dx;
      placed = base.bottleneck_zone < 0 || b <= zs - dx || a >= ze + dx;
    }
    if (placed) dr.incidents.push_back(inc);
  }
  const int n_slow = UniformInt(g, 0, o.slowdowns_max);
  for (int k = 0; k < n_slow; ++k) {
    DayDraw::Slowdown s;
    s.speed_mps = Uniform(g, o.slowdown_speed_min_mps, o.slowdown_speed_max_mps);
    s.alpha = Uniform(g, o.slowdown_alpha_min, o.slowdown_alpha_max);
    const double dur = Uniform(g, o.slowdown_duration_min_s, o.slowdown_duration_max_s);
    s.start_s = Uniform(g, 0.0, std::max(0.0, base.duration_s - dur));
    s.end_s = s.start_s + dur;
    s.position_m = Uniform(g, 0.05 * base.road.length_m, 0.7 * base.road.length_m);
    dr.slowdowns.push_back(s);
  }
  if (draw_out) *draw_out = dr;
  return SimulateDraw(base, o, dr, SplitMix64(seed + static_cast<uint64_t>(day)), day);
}

DaySeries SimulateDraw(const DayBase& base, const DatasetOptions& o, const DayDraw& dr,
                       uint64_t noise_seed, int32_t day) {
  model::RoadSpec spec = base.road;
  if (base.bottleneck_zone >= 0) {
    model::ZoneSpec& z = spec.zones[base.bottleneck_zone];
    z.start_m += dr.zone_shift_m;
    z.end_m += dr.zone_shift_m;
    // envs/env_config.h ZoneLawAtSeverity: the speed drop of the zone law times severity.
    z.law = model::ScaleZoneDrop(z.law, z.speed_limit_mps, dr.severity);
  }
  const model::RoadModel m = model::BuildRoadModel(spec);
  model::RoadData d =
      model::InitRoadData(m, std::vector<double>(m.cells, dr.initial_density_veh_per_m));
  model::Workspace ws;
  std::mt19937_64 noise(noise_seed);
  std::vector<char> dynamic_cell(m.cells, 0);
  for (const auto& z : m.dynamic_zones)
    for (int j = z.first_cell; j < z.last_cell; ++j) dynamic_cell[j] = 1;

  const std::vector<double> edges = model::SegmentEdges(m.length_m, base.segment_length_m);
  const model::CellBins bins = model::MakeCellBins(edges, m.dx, m.cells);
  const std::size_t ns = edges.size() - 1;
  DaySeries out;
  out.day = day;
  out.time_of_day0_s = base.day_start_s;
  // The one segment measurement and noise rule (src/model/segment_measurement.h).
  model::SegmentMeasurement sm;
  sm.space_mean = base.space_mean;
  sm.noise_std_mps = o.noise_std_mps;
  sm.max_speed_mps = base.max_speed_mps;
  std::vector<double> seg(ns);
  auto measure = [&] {
    model::MeasureSegments(m, d, bins, sm, noise, seg.data());
    out.speed_mps.insert(out.speed_mps.end(), seg.begin(), seg.end());
  };
  measure();
  const int64_t frames = static_cast<int64_t>(std::floor(base.duration_s / o.step_s + 1e-9));
  const int64_t subs =
      std::max<int64_t>(1, static_cast<int64_t>(std::round(o.step_s / base.substep_s)));
  const double sub = o.step_s / static_cast<double>(subs);
  std::vector<char> slow_active(dr.slowdowns.size(), 0);
  std::vector<int64_t> slow_id(dr.slowdowns.size(), -1);
  for (int64_t f = 1; f <= frames; ++f) {
    for (int64_t s = 0; s < subs; ++s) {
      const double t0 = d.t;
      const double t1 = static_cast<double>(f - 1) * o.step_s + static_cast<double>(s + 1) * sub;
      // Incidents: the static speed limit, lowered where an incident is active.
      for (int j = 0; j < m.cells; ++j)
        if (!dynamic_cell[j]) d.gamma[j] = m.gamma[j];
      for (const auto& inc : dr.incidents) {
        if (t0 + 1e-9 < inc.start_s || t0 + 1e-9 >= inc.end_s) continue;
        for (int j = inc.first_cell; j < inc.last_cell; ++j)
          if (!dynamic_cell[j]) d.gamma[j] = std::min(m.gamma[j], inc.speed_mps);
      }
      // Rolling slowdowns: a slow moving bottleneck enters at start_s, speeds up at end_s.
      for (std::size_t k = 0; k < dr.slowdowns.size(); ++k) {
        const auto& sd = dr.slowdowns[k];
        if (!slow_active[k] && slow_id[k] < 0 && t0 + 1e-9 >= sd.start_s && t0 < sd.end_s) {
          model::AvState av;
          av.position_m = sd.position_m;
          av.max_speed_mps = sd.speed_mps;
          av.alpha = sd.alpha;
          const int cell = std::clamp(static_cast<int>(av.position_m / m.dx), 0, m.cells - 1);
          av.speed_mps =
              std::min(sd.speed_mps, model::Speed(d.gamma[cell], m.rho_max, d.rho[cell]));
          av.id = static_cast<int64_t>(k);
          slow_id[k] = av.id;
          slow_active[k] = 1;
          d.avs.push_back(av);
        }
        if (slow_active[k] && t0 + 1e-9 >= sd.end_s) {
          for (auto& av : d.avs)
            if (av.id == slow_id[k]) av.max_speed_mps = kInf;
          slow_active[k] = 0;
        }
      }
      d.inflow_veh_per_s = dr.demand_level *
                           base.demand.Integral(t0 - dr.demand_shift_s, t1 - dr.demand_shift_s) /
                           (t1 - t0);
      model::AdvanceTo(m, d, t1, ws);
      d.avs.erase(std::remove_if(d.avs.begin(), d.avs.end(),
                                 [](const model::AvState& a) { return !a.on_road; }),
                  d.avs.end());
    }
    measure();
  }
  return out;
}

TseDataset GenerateDataset(const DayBase& base, const DatasetOptions& o, uint64_t seed, int days,
                           const std::string& config_text, const EnvDaysFn& env_days) {
  o.Validate();
  base.frontier.Validate("tse.frontier");
  if (days < 1) throw InputError("--days must be >= 1");
  TseDataset ds;
  ds.segment_position_m = SegmentCentres(base);
  ds.history_steps = o.history_steps;
  ds.step_s = o.step_s;
  ds.horizon_s = o.horizon_s;
  ds.congested_speed_mps = base.frontier.congested_speed_mps;
  ds.min_speed_drop_mps = base.frontier.min_speed_drop_mps;
  ds.source = "simulated: vsl tse dataset (PDE model mornings, seed " + std::to_string(seed) + ")";
  ds.config = config_text;
  std::vector<int32_t> env_ids;
  for (int k = 0; k < days; ++k)
    if (IsEnvDay(o.env_days_fraction, k)) env_ids.push_back(k);
  std::vector<DaySeries> env_series;
  if (!env_ids.empty()) {
    if (!env_days) throw InputError("tse.data.env_days_fraction > 0 needs the environment");
    env_series = env_days(env_ids);
    if (env_series.size() != env_ids.size()) throw std::runtime_error("env days: wrong count");
  }
  std::size_t next_env = 0;
  for (int k = 0; k < days; ++k) {
    if (next_env < env_ids.size() && env_ids[next_env] == k) {
      AppendDaySamples(env_series[next_env++], &ds);
    } else {
      AppendDaySamples(SimulateDay(base, o, seed, k), &ds);
    }
  }
  return ds;
}

}  // namespace vsl::tse
