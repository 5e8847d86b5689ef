// TOML -> EnvConfig (env_factory.h). Keys, units and defaults: configs/default.toml.
#include "envs/env_factory.h"

#include <map>
#include <optional>

#include "envs/traffic_env.h"
#include "src/io/design_config.h"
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

int GetInt32(const ConfigTable& t, const std::string& key, int def) {
  const int64_t v = t.GetInt(key, def);
  if (v < -1000000000 || v > 1000000000) t.Fail(key, "value out of range");
  return static_cast<int>(v);
}

}  // namespace

EnvConfig ParseEnvConfig(const ConfigTable& root) {
  EnvConfig c;
  std::map<std::string, ConfigTable> tables;
  auto table = [&](const char* name) -> std::optional<ConfigTable> {
    std::optional<ConfigTable> t = root.GetTable(name);
    if (t) tables.emplace(name, *t);
    return t;
  };

  const ConfigTable road = vsl::io::RequireTable(root, "road");
  tables.emplace("road", road);
  c.road = vsl::io::ParseRoad(road);
  const ConfigTable boundary = vsl::io::RequireTable(root, "boundary");
  tables.emplace("boundary", boundary);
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
    ControlOptions& o = c.control;
    o.interval_s = t->GetDouble("interval_s", o.interval_s);
    o.substep_s = t->GetDouble("substep_s", o.substep_s);
    o.grid_step_m = t->GetDouble("grid_step_m", o.grid_step_m);
    o.cfl = t->GetDouble("cfl", o.cfl);
  }
  if (auto t = table("observation")) {
    ObservationOptions& o = c.observation;
    o.offsets_m = t->GetDoubleArray("offsets_m", o.offsets_m);
    o.segment_length_m = t->GetDouble("segment_length_m", o.segment_length_m);
    o.segment_speed = Word(*t, "segment_speed", "space_mean", {"space_mean", "cell_mean"}) ==
                              "space_mean"
                          ? SegmentSpeed::kSpaceMean
                          : SegmentSpeed::kCellMean;
    o.latency_s = t->GetDouble("latency_s", o.latency_s);
    o.noise_std_mps = t->GetDouble("noise_std_mps", o.noise_std_mps);
    o.day_start_s = t->GetDouble("day_start_s", o.day_start_s);
    o.predictor = t->GetString("predictor", o.predictor);
  }
  if (auto t = table("smoothing")) {
    design::KernelOptions& k = c.smoothing;
    k.kernel = design::ParseKernel(t->GetString("kernel", "uniform"), t->Path("kernel"));
    k.window_m = t->GetDouble("window_m", k.window_m);
    k.sigma_m = t->GetDouble("sigma_m", k.sigma_m);
  }
  if (auto t = table("action")) {
    c.action.rho_b_min_veh_per_m = t->GetDouble("rho_b_min_veh_per_m", c.action.rho_b_min_veh_per_m);
    c.action.rho_b_max_veh_per_m = t->GetDouble("rho_b_max_veh_per_m", c.action.rho_b_max_veh_per_m);
  }
  if (auto t = table("buffer")) {
    BufferOptions& b = c.buffer;
    b.locate = Word(*t, "locate", "zone", {"zone", "identify"}) == "zone" ? LocateMode::kZone
                                                                          : LocateMode::kIdentify;
    b.density_source = Word(*t, "density_source", "model", {"model", "fd"}) == "model"
                           ? DensitySource::kModel
                           : DensitySource::kFd;
    b.zone_anchor_downstream =
        Word(*t, "zone_anchor", "start", {"start", "end"}) == "end";
    vsl::io::ParseDesignKeys(*t, &b.design);
    design::FrontierOptions& f = b.frontier;
    f.congested_speed_mps = t->GetDouble("congested_speed_mps", f.congested_speed_mps);
    f.min_speed_drop_mps = t->GetDouble("min_speed_drop_mps", f.min_speed_drop_mps);
    f.persistence_updates = GetInt32(*t, "persistence_updates", f.persistence_updates);
    f.standing_tolerance_m = t->GetDouble("standing_tolerance_m", f.standing_tolerance_m);
    f.max_match_distance_m = t->GetDouble("max_match_distance_m", f.max_match_distance_m);
    f.min_shock_speed_mps = t->GetDouble("min_shock_speed_mps", f.min_shock_speed_mps);
    f.shock_residual_tolerance_m =
        t->GetDouble("shock_residual_tolerance_m", f.shock_residual_tolerance_m);
  }
  if (auto t = table("reward")) c.reward.scale = t->GetDouble("scale", c.reward.scale);
  if (auto t = table("mpc")) vsl::io::ParseMpcKeys(*t, &c.mpc);
  if (auto t = table("av")) {
    c.av.penetration = t->GetDouble("penetration", c.av.penetration);
    c.av.alpha = t->GetDouble("alpha", c.av.alpha);
  }

  // One set of checks (EnvConfig::Validate); here they only gain the file and line.
  try {
    c.Validate();
  } catch (const EnvConfigError& e) {
    std::string table_name = e.table(), key = e.key();
    if (table_name == "demand" && key == "constant_veh_per_s") {
      table_name = "boundary";
      key = "inflow_veh_per_s";
    }
    auto it = tables.find(table_name);
    if (it != tables.end()) it->second.Fail(key, e.message());
    root.Fail(table_name + "." + key, e.message());
  } catch (const InputError& e) {
    // Messages of src/design validators start with "<table>.<key> ...".
    const std::string msg = e.what();
    const size_t dot = msg.find('.');
    const size_t end = msg.find_first_of(" :", dot == std::string::npos ? 0 : dot);
    if (dot != std::string::npos && end != std::string::npos) {
      auto it = tables.find(msg.substr(0, dot));
      if (it != tables.end()) {
        const std::string key = msg.substr(dot + 1, end - dot - 1);
        it->second.Fail(key, msg.substr(end + (msg[end] == ':' ? 1 : 0)));
      }
    }
    throw;
  }
  return c;
}

std::unique_ptr<VecEnv> MakeVecEnv(const ConfigTable& root, int num_envs, int threads) {
  return std::make_unique<TrafficVecEnv>(ParseEnvConfig(root), num_envs, threads);
}

}  // namespace vsl::envs
