// TOML -> EnvConfig (env_factory.h). Keys, units and defaults: configs/default.toml.
#include "envs/env_factory.h"

#include <optional>

#include "envs/traffic_env.h"
#include "src/control/control_options.h"
#include "src/io/config_fields.h"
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

SegmentSpeed ReadSegmentSpeed(const ConfigTable& t, const char* key, SegmentSpeed) {
  return Word(t, key, "space_mean", {"space_mean", "cell_mean"}) == "space_mean"
             ? SegmentSpeed::kSpaceMean
             : SegmentSpeed::kCellMean;
}

DensitySource ReadDensitySource(const ConfigTable& t, const char* key, DensitySource) {
  return Word(t, key, "fd", {"fd", "model"}) == "model" ? DensitySource::kModel
                                                        : DensitySource::kFd;
}

ZoneSource ReadZoneSource(const ConfigTable& t, const char* key, ZoneSource) {
  const std::string w =
      Word(t, key, "pings", {"pings", "oracle", "oracle_capacity", "oracle_density"});
  if (w == "oracle") return ZoneSource::kOracle;
  if (w == "oracle_capacity") return ZoneSource::kOracleCapacity;
  if (w == "oracle_density") return ZoneSource::kOracleDensity;
  return ZoneSource::kPings;
}

model::AvLaw ReadAvLaw(const ConfigTable& t, const char* key, model::AvLaw def) {
  return io::ParseAvLaw(t, key, def);
}

// The keys of each env table, bound to their fields (src/io/config_fields.h); the bounds
// are EnvConfig::Validate. [road], [boundary] and the pipeline's tables have parsers of
// their own (src/io/scenario_config.h, src/control/control_options.h).
struct DemandKeys {
  template <class Self, class F>
  static void Fields(Self& d, F& f) {
    f("times_s", d.times_s);
    f("inflow_veh_per_s", d.inflow_veh_per_s);
    f("level_min", d.level_min);
    f("level_max", d.level_max);
    f("time_shift_max_s", d.time_shift_max_s);
  }
};

struct EpisodeKeys {
  template <class Self, class F>
  static void Fields(Self& e, F& f) {
    f("duration_s", e.duration_s);
    f("initial_density_min_veh_per_m", e.initial_density_min_veh_per_m);
    f("initial_density_max_veh_per_m", e.initial_density_max_veh_per_m);
    f("severity_min", e.severity_min);
    f("severity_max", e.severity_max);
    f("terminate_on_queue_veh", e.terminate_on_queue_veh);
  }
};

struct ControlKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("interval_s", o.interval_s);
    f("substep_s", o.substep_s);
    f("grid_step_m", o.grid_step_m);
    f("cfl", o.cfl);
  }
};

struct ObservationKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("offsets_m", o.offsets_m);
    f("segment_length_m", o.segment_length_m);
    f.Parsed("segment_speed", o.segment_speed, ReadSegmentSpeed);
    f("latency_s", o.latency_s);
    f("noise_std_mps", o.noise_std_mps);
    f("day_start_s", o.day_start_s);
    f("predictor", o.predictor);
    f("pings", o.pings);
    f.Parsed("density_source", o.density_source, ReadDensitySource);
    f("memory_snapshots", o.memory.snapshots);
    f("memory_actions", o.memory.actions);
    f("density_channel", o.density_channel);
    f("gap_noise_rel", o.gap_noise_rel);
    f("gaps", o.gaps);
    f.Parsed("zone_source", o.zone_source, ReadZoneSource);
  }
};

struct ActionKeys {
  template <class Self, class F>
  static void Fields(Self& a, F& f) {
    f("rho_b_min_veh_per_m", a.rho_b_min_veh_per_m);
    f("rho_b_max_veh_per_m", a.rho_b_max_veh_per_m);
    f("off_band_veh_per_m", a.off_band_veh_per_m);
  }
};

struct RewardKeys {
  template <class Self, class F>
  static void Fields(Self& r, F& f) {
    f("scale", r.scale);
  }
};

struct AvKeys {
  template <class Self, class F>
  static void Fields(Self& a, F& f) {
    f("penetration", a.penetration);
    f("alpha", a.alpha);
    f.Parsed("law", a.law, ReadAvLaw);
    f("jam_spacing_m", a.jam_spacing_m);
    f("time_headway_s", a.time_headway_s);
    f("passing", a.passing);
  }
};

}  // namespace

EnvConfig ParseEnvConfig(const ConfigTable& root) {
  EnvConfig c;
  auto table = [&](const char* name) { return root.GetTable(name); };

  const ConfigTable road = vsl::io::RequireTable(root, "road");
  c.road = vsl::io::ParseRoad(road);
  const ConfigTable boundary = vsl::io::RequireTable(root, "boundary");
  vsl::io::ParseBoundary(&boundary, c.road);

  io::ReadTable(root, "demand", c.demand, DemandKeys{});
  c.demand.constant_veh_per_s = c.road.inflow_veh_per_s;

  io::ReadTable(root, "episode", c.episode, EpisodeKeys{});
  io::ReadTable(root, "control", c.control, ControlKeys{});
  io::ReadTable(root, "observation", c.observation, ObservationKeys{});
  io::ReadTable(root, "action", c.action, ActionKeys{});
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
  io::ReadTable(root, "reward", c.reward, RewardKeys{});
  // [calibration] (`vsl calibrate --twin-out`, src/microsim/calibration_report.h): where a
  // PDE twin came from. Read so that it travels with the config (a run's config.toml keeps
  // it); the env uses none of it.
  if (auto t = table("calibration"))
    for (const char* k : {"run_records", "probe_records", "base_config", "world"})
      if (t->Has(k)) t->GetString(k);
  io::ReadTable(root, "av", c.av, AvKeys{});

  // One set of checks (EnvConfig::Validate); here they only gain the file and line.
  io::WithKeyLocations(root.config(), [&] { c.Validate(); });
  return c;
}

std::unique_ptr<VecEnv> MakeVecEnv(const ConfigTable& root, int num_envs, int threads) {
  return std::make_unique<TrafficVecEnv>(ParseEnvConfig(root), num_envs, threads);
}

}  // namespace vsl::envs
