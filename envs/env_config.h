// Immutable configuration of the traffic RL environment (envpool-style spec/state split):
// one options struct per config table, each with a Validate() that throws vsl::KeyError
// naming the dotted key and the value. The factory (env_factory.h) attaches the file and
// line (io::WithKeyLocations), so every check lives here once. The target-speed pipeline's
// own tables ([planner] input keys, [smoothing], [fd], [buffer], [bottleneck], [mpc]) are
// the control layer's (src/control/control_options.h), read by its parser: the keys mean
// what they mean in `vsl plan`.
//
// Units are SI; keys carry their units (DESIGN.md section 5). The documented defaults of
// the shipped corridor are in configs/default.toml.
#ifndef VSL_ENVS_ENV_CONFIG_H_
#define VSL_ENVS_ENV_CONFIG_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "src/control/buffer_policy.h"
#include "src/control/control_options.h"
#include "src/model/road.h"
#include "src/tse/predictor.h"
#include "src/util/input_error.h"

namespace vsl::envs {

// Elements the zone inputs (planner.zone_inputs) add to each observation row, for the
// rooms above envs (agents' export), which do not include src/control themselves.
inline constexpr std::size_t kZoneInputsPerRow = control::kZoneInputs;

// [demand] Upstream demand d(t) (veh/s, all lanes) over the episode time t in [0, duration]:
// piecewise linear through (times_s[k], inflow_veh_per_s[k]), constant outside the knots
// (a morning peak: ramp up, plateau, ramp down). Per episode the profile is scaled by a
// level L ~ U[level_min, level_max] and shifted in time by S ~ U[-time_shift_max_s,
// +time_shift_max_s]:  d_episode(t) = L * d(t - S).
// Without knots (times_s empty) the demand is the constant boundary.inflow_veh_per_s.
// The solver sees the exact mean of d_episode over each substep (control.substep_s), so
// the admitted demand integrates the profile exactly.
struct DemandOptions {
  std::vector<double> times_s;           // strictly increasing, finite
  std::vector<double> inflow_veh_per_s;  // same size, >= 0
  double constant_veh_per_s = 0.0;       // used when times_s is empty (boundary inflow)
  double level_min = 1.0;                // 0 < level_min <= level_max
  double level_max = 1.0;
  double time_shift_max_s = 0.0;  // >= 0
  void Validate() const;
  // d(t) without level/shift, and its exact integral over [a, b] (a <= b).
  double Rate(double t) const;
  double Integral(double a, double b) const;
};

// [episode]
struct EpisodeOptions {
  double duration_s = 7200.0;  // > 0, a multiple of control.interval_s (truncation)
  // Initial state: uniform density rho_0 ~ U[min, max] over the road (veh/m).
  double initial_density_min_veh_per_m = 0.02;
  double initial_density_max_veh_per_m = 0.05;
  // Bottleneck severity s ~ U[severity_min, severity_max] scales the speed drop of the
  // dynamic zone law: congested_speed_limit = speed_limit - s (speed_limit -
  // congested_speed_limit_configured). s = 1 is the configured law.
  double severity_min = 1.0;
  double severity_max = 1.0;
  // Optional terminal condition (gridlock guard): terminated = 1 when the upstream point
  // queue exceeds this many vehicles. 0 = off (the default: the MDP only truncates).
  double terminate_on_queue_veh = 0.0;
  void Validate() const;
};

// [control] The env's time stepping and the planner grid spacing.
struct StepOptions {
  double interval_s = 60.0;    // one env step = one control interval, > 0
  double substep_s = 15.0;     // demand update / AV insertion period; divides interval_s
  double grid_step_m = 100.0;  // design grid spacing, > 0
  double cfl = 0.9;            // solver CFL number, (0, 1]
  void Validate() const;
};

enum class SegmentSpeed { kSpaceMean, kCellMean };
// Where the design's density comes from: kFd, the FD of the fused speeds (what the deployed
// planner has); kModel, the simulator's cell densities averaged onto the planner grid (an
// oracle no deployment has; for comparisons).
enum class DensitySource { kModel, kFd };
// Where the zone inputs come from (planner.zone_inputs): the pings (src/control/
// zone_estimate.h, as deployed) or the simulator (an oracle: the episode's own zone
// capacity and the zone's mean density; no deployment has them).
// "oracle_capacity" / "oracle_density": one of the two from the simulator, the other from
// the pings (which of the two a perfect estimate is worth).
enum class ZoneSource { kPings, kOracle, kOracleCapacity, kOracleDensity };

// [observation] What the env's control layer sees: INRIX-like segment speeds with latency
// and noise, the AVs' pings, and the observation vector.
struct ObservationOptions {
  // Offsets (m) from the primary site's bottleneck head x_bn (the pipeline's, see
  // src/control/pipeline.h; without any site: the first known head, else the bottleneck
  // zone's upstream end), strictly increasing; negative = upstream. The observation is the
  // smoothed fused speed (m/s) there: what the deployed planner gives the policy.
  std::vector<double> offsets_m = {-5000, -4000, -3000, -2000, -1500, -1000,
                                   -500,  -250,  0,     250,   500};
  double segment_length_m = 400.0;  // INRIX-like segment length, > 0
  // Segment speed: kSpaceMean = sum q / sum rho over the segment's cells (space-mean speed,
  // what loop/probe averages estimate), kCellMean = mean of cell speeds.
  SegmentSpeed segment_speed = SegmentSpeed::kSpaceMean;
  double latency_s = 0.0;      // data latency, a multiple of control.interval_s, >= 0
  double noise_std_mps = 0.0;  // Gaussian measurement noise per segment, >= 0
  // Time of day (s after midnight, [0, 86400)) of episode time 0: the TSE predictor's
  // time-of-day input, and the clock of the `vsl tse dataset` mornings. 23400 = 06:30.
  double day_start_s = 23400.0;
  // TSE prediction (paper, "Prediction Module"; src/tse/predictor.h): "none", or the path
  // of an exported predictor (vsl tse export) that forecasts the segment speeds latency_s
  // ahead of the delayed snapshots; the observation and the design then use the forecast.
  // envs/ never loads the file (no LibTorch here): the command that builds the env loads
  // it into predictor_impl (vsl evaluate and vsl train do); TrafficVecEnv rejects a path
  // without one.
  std::string predictor = "none";
  std::shared_ptr<const tse::SpeedPredictor> predictor_impl;
  // AV pings (paper, "Fusion Module"): every AV on the road reports its position and speed
  // at the end of every substep (control.substep_s; the field's ~2 s pings, averaged per
  // vehicle over the fusion window, cover the same stretch); the pipeline fuses those of
  // planner.fusion_window_s. Fresh: pings carry no latency, as in the field.
  bool pings = true;
  DensitySource density_source = DensitySource::kFd;
  // Observation memory (issue 27; src/control/observation_memory.h): the policy's row is the
  // last memory_snapshots observations and the last memory_actions rho_b, stacked. 1 and 0
  // (the defaults): the observation itself, bit for bit as before.
  control::MemoryLayout memory;
  // The density channel (issue 27; src/control/fusion.h): every AV's ping carries the space
  // gap to its leader that the local density implies, planner.lanes_per_profile / k -
  // planner.vehicle_length_m with k = rho(cell of the AV) (1 + gap_noise_rel * N(0, 1))
  // (gap_noise_rel stands for the spread of one gap around the local mean spacing), no gap
  // beyond planner.max_gap_m (no leader in radar range); the pipeline fuses them
  // (planner.density_channel on) and the observation row is the speeds, then the densities
  // at the same offsets (pipeline.h ObserveDensityAt). false (default): as before.
  bool density_channel = false;
  double gap_noise_rel = 0.3;
  // gaps = false: the AVs' pings carry no gap (an old ping file, or AVs without a radar);
  // the density channel then reads only the count channel (planner.count_penetration,
  // fusion.h) and the FD.
  bool gaps = true;
  // With planner.zone_inputs: "pings" (default, the deployed estimate) or "oracle" (the
  // episode's drawn zone capacity and the zone's mean density, to measure what a perfect
  // estimate is worth; docs/results.md, issue 27 item 5, session 11), "oracle_capacity" or
  // "oracle_density" (that one from the simulator, the other from the pings). No parity:
  // the planner has no oracle.
  ZoneSource zone_source = ZoneSource::kPings;
  void Validate() const;
};

// [action] The policy's rho_b in [rho_b_min, rho_b_max]. "No buffer" as an action (issue 26,
// opt-in): off_band_veh_per_m > 0 widens the range to [rho_b_min, rho_b_max + off_band]
// and an action above rho_b_max designs no buffer (control::RhoBOfAction: rho_b = 0, the
// design's kOff, target = the smoothed TSE exactly); constant:off is the range's top. It also
// turns the guard on by default (guard.enabled, control_options.h). 0 (the default): the
// range and every output as before, bit for bit.
struct ActionOptions {
  double rho_b_min_veh_per_m = 0.05;
  double rho_b_max_veh_per_m = 0.2;
  double off_band_veh_per_m = 0.0;  // 0, or >= 1e-6 (a float action must land in the band)
  // rho_b_max when the range includes "off", nullopt otherwise.
  std::optional<double> OffAbove() const;
  // The top of the action range: rho_b_max + off_band.
  double High() const { return rho_b_max_veh_per_m + off_band_veh_per_m; }
  void Validate(double rho_max) const;
};

// [reward] reward = bottleneck discharge (veh/h) * scale.
struct RewardOptions {
  double scale = 1e-3;  // > 0; veh/h * 1e-3 keeps rewards O(1)
  void Validate() const;
};

// [av]
struct AvOptions {
  double penetration = 0.04;  // AV share of the admitted inflow, [0, 1]
  double alpha = 0.6;         // flux-constraint parameter alpha in (0, 1)
  // law "car_following" (one lane, src/model/road.h AvLaw): the AV's platoon flows at
  // w / (jam_spacing_m + w time_headway_s); alpha is then unused.
  model::AvLaw law = model::AvLaw::kAlpha;
  double jam_spacing_m = 7.0;   // s0 + vehicle length, > 0
  double time_headway_s = 1.2;  // T, > 0
  // passing = false (issue 16, one lane; needs law "car_following"): nobody passes an AV in
  // the solver either. Its flux constraint is F = 0 (alpha = 0 in the scheme of
  // src/model/moving_bottleneck.h): the non-classical shock joins rho_hat(V) = rho_max (1 -
  // V / gamma) behind the AV to vacuum ahead of it, so the vehicles ahead drive off and the
  // ones that reach it queue behind it, as in one lane. The car-following law's platoon then
  // flows at f(rho_hat(V)) once it has formed (not at once, as through the law's alpha_cf
  // shock), and the design still meters with the law's q_cf. true: the law as it is.
  bool passing = true;
  void Validate() const;
};

struct EnvConfig {
  model::RoadSpec road;  // [road], [[road.zone]], [boundary]; upstream must be inflow
  DemandOptions demand;
  EpisodeOptions episode;
  StepOptions control;
  ObservationOptions observation;
  ActionOptions action;
  RewardOptions reward;
  AvOptions av;
  // The control layer's options as the tables give them ([planner] input and fusion keys,
  // [smoothing], [fd], [buffer], [bottleneck], [mpc]); the env fills in the rest
  // (PipelineOptions). buffer.alpha is not a key here: the design takes av.alpha.
  control::ControlOptions pipeline;
  bool fd_from_road = true;  // no [fd] table: the design FD is the road's
  // Throws vsl::KeyError (cross-table checks included: duration and latency multiples of
  // the interval, a dynamic zone present, latency within planner.max_snapshot_age_s).
  void Validate() const;
  // Index into road.zones of the bottleneck zone: the first dynamic zone (-1 if none).
  int BottleneckZone() const;
  // The observation row before memory (pipeline.h SiteObservations): the speeds at
  // observation.offsets_m, then the densities with the density channel, then the zone
  // inputs with planner.zone_inputs.
  size_t ObservationRowWidth() const;
  // The road's Greenshields FD (gamma = road.speed_limit_mps, rho_max).
  design::GreenshieldsFd RoadFd() const;
  // The bottleneck zone's law with its speed drop scaled by severity (episode draw).
  model::DynamicZoneLaw ZoneLawAtSeverity(double severity) const;
  // The pipeline the env runs: `pipeline` with the corridor [0, road.length_m], the grid
  // step control.grid_step_m, one lane (label 1: the PDE lumps the lanes), the road's FD
  // unless [fd] gives one, the AVs' alpha and, in preventive mode with
  // buffer.metered_capacity_veh_per_s = 0, the bottleneck zone's metered capacity at
  // episode.severity_min (the best day's: the design never releases faster than that and
  // never sees the episode's own severity; which slower rate is safe is the policy's call).
  control::ControlOptions PipelineOptions() const;
  // The site parameters of `vsl analyze` for this corridor (tools/analyze_cmd.cc) and of the
  // env's guard (PipelineOptions fills guard.site with it): the road's FD, the AVs' law, the
  // bottleneck zone's metered capacity and dropped discharge at the nominal severity 1, the
  // design's floor and margin, the demand and the episode.
  design::ControllabilityInput SiteInput() const;
  int MaxEpisodeSteps() const;
  int LatencySteps() const;
  int SubstepsPerInterval() const;
};

// Integer ratio a / b when a is a multiple of b to 1e-9 relative (else -1).
int IntegerRatio(double a, double b);

}  // namespace vsl::envs

#endif  // VSL_ENVS_ENV_CONFIG_H_
