// TOML -> EnvConfig (env_factory.h). Keys, units and defaults: configs/default.toml.
#include "envs/env_factory.h"

#include <optional>

#include "envs/traffic_env.h"
#include "src/control/control_options.h"
#include "src/io/scenario_config.h"

namespace vsl::envs {
namespace {

using vsl::io::ConfigTable;

std::string Word(const ConfigTable& t, const std::string& key, const std::string& def,
                 std::initializer_list<const char*> allowed) {
  const std::string v = t.GetString(key, def);
  std::string list;
  for (const char* a : allowed) {
    if (v == a) return v;
    list += std::string(list.empty() ? "" : ", ") + "\"" + a + "\"";
  }
  t.Fail(key, "unknown value \"" + v + "\" (expected one of " + list + ")");
}

}  // namespace

EnvConfig ParseEnvConfig(const ConfigTable& root) {
  EnvConfig c;
  auto table = [&](const char* name) { return root.GetTable(name); };

  const ConfigTable road = vsl::io::RequireTable(root, "road");
  c.road = vsl::io::ParseRoad(road);
  const ConfigTable boundary = vsl::io::RequireTable(root, "boundary");
  vsl::io::ParseBoundary(&boundary, c.road);

  if (auto t = table("demand")) {
    c.demand.times_s = t->GetDoubleArray("times_s", {});
    c.demand.inflow_veh_per_s = t->GetDoubleArray("inflow_veh_per_s", {});
    c.demand.level_min = t->GetDouble("level_min", c.demand.level_min);
    c.demand.level_max = t->GetDouble("level_max", c.demand.level_max);
    c.demand.time_shift_max_s = t->GetDouble("time_shift_max_s", c.demand.time_shift_max_s);
  }
  c.demand.constant_veh_per_s = c.road.inflow_veh_per_s;

  if (auto t = table("episode")) {
    EpisodeOptions& e = c.episode;
    e.duration_s = t->GetDouble("duration_s", e.duration_s);
    e.initial_density_min_veh_per_m =
        t->GetDouble("initial_density_min_veh_per_m", e.initial_density_min_veh_per_m);
    e.initial_density_max_veh_per_m =
        t->GetDouble("initial_density_max_veh_per_m", e.initial_density_max_veh_per_m);
    e.severity_min = t->GetDouble("severity_min", e.severity_min);
    e.severity_max = t->GetDouble("severity_max", e.severity_max);
    e.terminate_on_queue_veh = t->GetDouble("terminate_on_queue_veh", e.terminate_on_queue_veh);
  }
  if (auto t = table("control")) {
    StepOptions& o = c.control;
    o.interval_s = t->GetDouble("interval_s", o.interval_s);
    o.substep_s = t->GetDouble("substep_s", o.substep_s);
    o.grid_step_m = t->GetDouble("grid_step_m", o.grid_step_m);
    o.cfl = t->GetDouble("cfl", o.cfl);
  }
  if (auto t = table("observation")) {
    ObservationOptions& o = c.observation;
    o.offsets_m = t->GetDoubleArray("offsets_m", o.offsets_m);
    o.segment_length_m = t->GetDouble("segment_length_m", o.segment_length_m);
    o.segment_speed =
        Word(*t, "segment_speed", "space_mean", {"space_mean", "cell_mean"}) == "space_mean"
            ? SegmentSpeed::kSpaceMean
            : SegmentSpeed::kCellMean;
    o.latency_s = t->GetDouble("latency_s", o.latency_s);
    o.noise_std_mps = t->GetDouble("noise_std_mps", o.noise_std_mps);
    o.day_start_s = t->GetDouble("day_start_s", o.day_start_s);
    o.predictor = t->GetString("predictor", o.predictor);
    o.pings = t->GetBool("pings", o.pings);
    o.density_source = Word(*t, "density_source", "fd", {"fd", "model"}) == "model"
                           ? DensitySource::kModel
                           : DensitySource::kFd;
    o.memory.snapshots = t->GetInt32("memory_snapshots", o.memory.snapshots);
    o.memory.actions = t->GetInt32("memory_actions", o.memory.actions);
    o.density_channel = t->GetBool("density_channel", o.density_channel);
    o.gap_noise_rel = t->GetDouble("gap_noise_rel", o.gap_noise_rel);
    o.gaps = t->GetBool("gaps", o.gaps);
  }
  if (auto t = table("action")) {
    c.action.rho_b_min_veh_per_m =
        t->GetDouble("rho_b_min_veh_per_m", c.action.rho_b_min_veh_per_m);
    c.action.rho_b_max_veh_per_m =
        t->GetDouble("rho_b_max_veh_per_m", c.action.rho_b_max_veh_per_m);
    c.action.off_band_veh_per_m = t->GetDouble("off_band_veh_per_m", c.action.off_band_veh_per_m);
  }
  // The guard (issue 26) is on by default where the action range includes "off".
  c.pipeline.guard.enabled = c.action.off_band_veh_per_m > 0.0;
  // The pipeline's tables, read by the control layer's parser (the planner's keys). The
  // env's defaults first: the fusion window is one control interval (the pings of the
  // interval that just ended).
  c.pipeline.fusion_window_s = c.control.interval_s;
  if (auto b = root.GetTable("buffer")) {
    for (const char* k : {"alpha", "av_law", "jam_spacing_m", "time_headway_s"})
      if (b->Has(k))
        b->Fail(k, std::string("not a key of an environment config: the design takes the AV "
                               "law of [av] (av.") +
                       (std::string(k) == "av_law" ? "law" : k) +
                       "), that of the AVs the env simulates");
  }
  c.fd_from_road = !root.GetTable("fd").has_value();
  control::ParseControlOptions(root.config(), control::CorridorKeys::kForbidden, &c.pipeline,
                               /*validate=*/false);
  if (auto t = table("reward")) c.reward.scale = t->GetDouble("scale", c.reward.scale);
  // [calibration] (`vsl calibrate --twin-out`, src/microsim/calibration_report.h): where a
  // PDE twin came from. Read so that it travels with the config (a run's config.toml keeps
  // it); the env uses none of it.
  if (auto t = table("calibration"))
    for (const char* k : {"run_records", "probe_records", "base_config", "world"})
      if (t->Has(k)) t->GetString(k);
  if (auto t = table("av")) {
    c.av.penetration = t->GetDouble("penetration", c.av.penetration);
    c.av.alpha = t->GetDouble("alpha", c.av.alpha);
    c.av.law = io::ParseAvLaw(*t, "law", c.av.law);
    c.av.jam_spacing_m = t->GetDouble("jam_spacing_m", c.av.jam_spacing_m);
    c.av.time_headway_s = t->GetDouble("time_headway_s", c.av.time_headway_s);
    c.av.passing = t->GetBool("passing", c.av.passing);
  }

  // One set of checks (EnvConfig::Validate); here they only gain the file and line.
  io::WithKeyLocations(root.config(), [&] { c.Validate(); });
  return c;
}

std::unique_ptr<VecEnv> MakeVecEnv(const ConfigTable& root, int num_envs, int threads) {
  return std::make_unique<TrafficVecEnv>(ParseEnvConfig(root), num_envs, threads);
}

}  // namespace vsl::envs
