// Simulated mornings for the TSE prediction dataset (`vsl tse dataset`; dataset.h). There is
// no field data here, so the INRIX history the paper trains on (January 2020 - October 2022)
// is replaced by mornings of the PDE model (src/model) on the environment's road, with
// INRIX-like segment speeds every step_s.
//
// Per day (seed + day, std::mt19937_64), so that both standing and moving frontiers occur:
//   - demand: the environment's morning peak (piecewise linear, [demand]) scaled by a level
//     ~ U[demand_level_min, demand_level_max] and shifted by ~ U[-demand_shift_max_s, +max];
//   - bottleneck: the dynamic zone (the standing bottleneck) shifted by
//     ~ U[-bottleneck_shift_max_m, +max] (snapped to whole cells, kept on the road), its
//     severity (the factor on the zone's speed drop, as envs/env_config.h
//     ZoneLawAtSeverity) ~ U[severity_min, severity_max];
//   - incidents: U{0..incidents_max} temporary speed drops (a lane-blocking crash, a
//     stalled car) of incident_length_m at a random place off the zone, speed
//     ~ U[incident_speed_min_mps, max] for ~ U[incident_duration_min_s, max]: a queue
//     stands behind them while they last and its head then moves upstream as the queue
//     discharges (a moving frontier);
//   - rolling slowdowns: U{0..slowdowns_max} moving bottlenecks of the PDE-ODE model (a slow
//     wide load or a police rolling slowdown: an AvState with max speed ~ U[slowdown_speed_
//     min_mps, max] and capacity fraction alpha ~ U[slowdown_alpha_min, max]) entering at
//     a random place for ~ U[slowdown_duration_min_s, max]: a frontier that moves
//     downstream with the vehicle;
//   - initial density ~ U[initial_density_min, max] (the environment's [episode]);
//   - measurement: the environment's INRIX-like segment speeds (envs/traffic_env.h step 4:
//     space-mean speed sum q / sum rho over the segment's cells, free-flow speed when
//     empty, plus Gaussian noise noise_std_mps floored at 0).
// Time advances in substeps of substep_s with the exact mean demand of each substep (as the
// environment); incidents and slowdowns switch at substep boundaries.
#ifndef VSL_SRC_TSE_DAY_SIMULATOR_H_
#define VSL_SRC_TSE_DAY_SIMULATOR_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "src/model/road.h"
#include "src/tse/dataset.h"

namespace vsl::tse {

// The environment's demand law (envs/env_config.h DemandOptions): piecewise linear through
// the knots, constant outside; empty knots = constant_veh_per_s.
struct DemandCurve {
  std::vector<double> times_s;
  std::vector<double> inflow_veh_per_s;
  double constant_veh_per_s = 0.0;
  double Rate(double t) const;
  double Integral(double a, double b) const;  // exact, a <= b
};

// What the generator takes from the environment config (tools/tse_cmd.cc fills it).
struct DayBase {
  model::RoadSpec road;      // upstream must be an inflow boundary
  int bottleneck_zone = -1;  // index of the dynamic zone in road.zones
  DemandCurve demand;
  double duration_s = 5400.0;       // one morning
  double substep_s = 15.0;          // demand / event update period
  double segment_length_m = 400.0;  // INRIX-like segments: edges 0, L, 2L, ..., length
  bool space_mean = true;           // false: mean of cell speeds (observation.segment_speed)
  double day_start_s = 23400.0;     // time of day of t = 0 (observation.day_start_s)
  // Noisy speeds are clipped to [0, max_speed_mps] (src/model/segment_measurement.h, the
  // env's rule; the planner's default planner.max_speed_mps).
  double max_speed_mps = 60.0;
  design::FrontierOptions frontier;  // the PeMS thresholds of the labels
};

// [tse.data] Per-day variation and the sample windows.
struct DatasetOptions {
  int history_steps = 6;
  double step_s = 60.0;
  double horizon_s = 180.0;
  double demand_level_min = 0.85;
  double demand_level_max = 1.10;
  double demand_shift_max_s = 900.0;
  double severity_min = 0.8;
  double severity_max = 1.2;
  double bottleneck_shift_max_m = 2000.0;
  double initial_density_min_veh_per_m = 0.03;
  double initial_density_max_veh_per_m = 0.06;
  int incidents_max = 2;
  double incident_length_m = 200.0;
  double incident_speed_min_mps = 3.0;
  double incident_speed_max_mps = 10.0;
  double incident_duration_min_s = 120.0;
  double incident_duration_max_s = 600.0;
  int slowdowns_max = 1;
  double slowdown_speed_min_mps = 4.0;
  double slowdown_speed_max_mps = 10.0;
  double slowdown_alpha_min = 0.3;
  double slowdown_alpha_max = 0.5;
  double slowdown_duration_min_s = 180.0;
  double slowdown_duration_max_s = 600.0;
  double noise_std_mps = 0.0;
  // Share of the days that are mornings of the environment itself under control
  // (envs/tse_days.h): day k is one iff floor((k + 1) f) > floor(k f) (spread evenly, so a
  // split by day id keeps the mix). env_controller: "constant" (a rho_b per day, uniform
  // over the action bounds) or "policy" (the exported policy env_policy, a path relative to
  // the TSE config's directory, drives them).
  double env_days_fraction = 0.0;
  std::string env_controller = "constant";
  std::string env_policy;
  // Throws vsl::InputError "<prefix>.<key> ..." naming the first bad key.
  void Validate(const std::string& prefix = "tse.data") const;
};

// What one day drew (reported by `vsl tse dataset`, and used by tests).
struct DayDraw {
  double demand_level = 1.0;
  double demand_shift_s = 0.0;
  double severity = 1.0;
  double zone_shift_m = 0.0;
  double initial_density_veh_per_m = 0.0;
  struct Incident {
    int first_cell = 0, last_cell = 0;  // [first, last)
    double start_s = 0.0, end_s = 0.0, speed_mps = 0.0;
  };
  struct Slowdown {
    double position_m = 0.0, start_s = 0.0, end_s = 0.0, speed_mps = 0.0, alpha = 0.5;
  };
  std::vector<Incident> incidents;
  std::vector<Slowdown> slowdowns;
};

// Segment centres of the base road (the environment's segment_centres_m()).
std::vector<double> SegmentCentres(const DayBase& base);
// Draws day `day` (seed + day) and simulates it: segment speeds every step_s from t = 0 to
// duration_s. base must be valid (BuildRoadModel accepts its road).
DaySeries SimulateDay(const DayBase& base, const DatasetOptions& opts, uint64_t seed, int32_t day,
                      DayDraw* draw = nullptr);
// Simulates the given draw (tests build draws by hand).
DaySeries SimulateDraw(const DayBase& base, const DatasetOptions& opts, const DayDraw& draw,
                       uint64_t noise_seed, int32_t day);
// Whether day k is an environment day (DatasetOptions::env_days_fraction).
bool IsEnvDay(double fraction, int k);
// Simulates the environment days of the given ids (envs/tse_days.h, bound by the tools).
using EnvDaysFn = std::function<std::vector<DaySeries>(const std::vector<int32_t>& day_ids)>;
// days mornings, windowed (AppendDaySamples) into one dataset in day order: PDE mornings
// (SimulateDay, seed + k) and, where IsEnvDay, environment mornings from env_days (required
// when env_days_fraction > 0).
TseDataset GenerateDataset(const DayBase& base, const DatasetOptions& opts, uint64_t seed, int days,
                           const std::string& config_text, const EnvDaysFn& env_days = nullptr);

}  // namespace vsl::tse

#endif  // VSL_SRC_TSE_DAY_SIMULATOR_H_
