// Headless evaluation (evaluation.h).
#include "envs/evaluation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <sstream>

#include "envs/traffic_env.h"
#include "src/io/hdf5_io.h"
#include "src/model/flux.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::envs {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string Fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

struct AvRecord {
  size_t frame;
  int col;
  double position, speed;
};
struct AvLog {
  std::map<int64_t, int> col;  // AV id -> column
  std::vector<AvRecord> records;
};

// Appends one frame of env i to f; AV samples go to log (laid out at the end).
void RecordFrame(const TrafficVecEnv& env, int i, bool with_target, double throughput, double rho_b,
                 EpisodeFields* f, AvLog* log) {
  const model::RoadModel& m = env.road_model(i);
  const model::RoadData& d = env.road_data(i);
  const size_t frame = f->t_s.size();
  f->t_s.push_back(d.t);
  for (int j = 0; j < m.cells; ++j) {
    f->density.push_back(d.rho[j]);
    f->speed.push_back(model::Speed(d.gamma[j], m.rho_max, d.rho[j]));
    f->target_speed.push_back(with_target && !d.target_speed.empty() ? d.target_speed[j] : kNaN);
  }
  f->cum_inflow.push_back(d.cum_inflow_veh);
  f->cum_outflow.push_back(d.cum_outflow_veh);
  f->queue.push_back(d.queue_veh);
  f->throughput_veh_per_h.push_back(throughput);
  f->rho_b.push_back(rho_b);
  if (env.pipeline_options().zone_inputs.enabled) {
    const control::LanePlan& L = env.plan(i).lanes.front();
    f->zone_severity.push_back(L.zone_severity);
    f->zone_capacity.push_back(L.zone_capacity_veh_per_s);
  }
  for (const model::AvState& a : d.avs) {
    if (!a.on_road) continue;
    auto it = log->col.find(a.id);
    if (it == log->col.end()) {
      it = log->col.emplace(a.id, static_cast<int>(f->av_ids.size())).first;
      f->av_ids.push_back(a.id);
    }
    log->records.push_back(AvRecord{frame, it->second, a.position_m, a.speed_mps});
  }
}

void LayoutAvs(const AvLog& log, EpisodeFields* f) {
  const size_t n_av = f->av_ids.size();
  f->av_position.assign(f->t_s.size() * n_av, kNaN);
  f->av_speed.assign(f->t_s.size() * n_av, kNaN);
  for (const AvRecord& r : log.records) {
    f->av_position[r.frame * n_av + r.col] = r.position;
    f->av_speed[r.frame * n_av + r.col] = r.speed;
  }
}

}  // namespace

Controller PolicyController(control::BufferPolicy* policy) {
  // The buffer is the controller's own: one Controller is not called concurrently.
  // Query maps "off" to rho_b = 0 (RhoBOfAction), which the env would clip to its lowest
  // action, the tightest buffer: an "off" goes to the env as the range's top (in the band),
  // which the env maps to "off" itself.
  auto buf = std::make_shared<std::vector<double>>();
  return [policy, buf](const std::vector<float>& obs, int n, int, std::vector<float>* a) {
    buf->resize(n);
    policy->Query(obs.data(), static_cast<size_t>(n), buf->data());
    a->resize(n);
    const bool band = policy->rho_b_off_above().has_value();
    for (int i = 0; i < n; ++i)
      (*a)[i] = static_cast<float>(band && (*buf)[i] == 0.0 ? policy->rho_b_max() : (*buf)[i]);
  };
}

void CheckObservationOffsets(const std::vector<double>& policy_offsets_m, const EnvConfig& cfg,
                             const std::string& policy_name, const std::string& config_name) {
  const std::vector<double>& want = cfg.observation.offsets_m;
  bool same = policy_offsets_m.size() == want.size();
  for (size_t i = 0; same && i < want.size(); ++i)
    same = std::abs(policy_offsets_m[i] - want[i]) < 1e-6;
  if (!same)
    throw InputError(policy_name + ": policy observation offsets (" +
                     std::to_string(policy_offsets_m.size()) +
                     " points) do not match observation.offsets_m of " + config_name);
}

void CheckObservationLayout(const control::BufferPolicy& policy, const EnvConfig& cfg,
                            const std::string& policy_name, const std::string& config_name) {
  if (policy.observes_density() != cfg.observation.density_channel)
    throw InputError(policy_name + ": the policy " +
                     (policy.observes_density() ? "observes" : "does not observe") +
                     " the density channel, observation.density_channel of " + config_name +
                     " is " + (cfg.observation.density_channel ? "true" : "false"));
  if (policy.observes_zone() != cfg.pipeline.zone_inputs.enabled)
    throw InputError(policy_name + ": the policy " +
                     (policy.observes_zone() ? "observes" : "does not observe") +
                     " the zone inputs, planner.zone_inputs of " + config_name + " is " +
                     (cfg.pipeline.zone_inputs.enabled ? "true" : "false"));
  const control::MemoryLayout policy_memory = policy.memory();
  const control::MemoryLayout& want = cfg.observation.memory;
  if (policy_memory != want) {
    const std::size_t n = cfg.observation.offsets_m.size();
    throw InputError(policy_name + ": policy observation memory (" + policy_memory.Describe(n) +
                     ") does not match observation.memory_snapshots / memory_actions of " +
                     config_name + " (" + want.Describe(n) + ")");
  }
}

std::vector<control::ControllerSpec> ExpandController(const control::ControllerSpec& spec,
                                                      const EnvConfig& cfg, int sweep_points) {
  if (spec.off() && !cfg.action.OffAbove())
    throw InputError(spec.name +
                     ": the action range has no \"off\" (set action.off_band_veh_per_m > 0)");
  return control::ExpandSweep(spec, cfg.action.rho_b_min_veh_per_m, cfg.action.rho_b_max_veh_per_m,
                              sweep_points, "eval.sweep_points", cfg.action.OffAbove().has_value());
}

EvalResult RunEpisodes(const EnvConfig& cfg, const std::string& name, const Controller* controller,
                       int episodes, uint64_t seed, int threads, bool record_fields,
                       control::TargetMode target) {
  if (episodes < 1)
    throw InputError("eval.episodes: value " + std::to_string(episodes) + " must be >= 1");
  TrafficVecEnv env(cfg, episodes, threads);
  env.SetAutoreset(false);
  env.SetControlEnabled(controller != nullptr);
  env.SetTargetMode(target);
  const EnvSpec& spec = env.spec();
  std::vector<float> obs;
  env.Reset(seed, &obs);
  std::vector<float> actions(episodes, static_cast<float>(spec.action_low));
  EvalResult r;
  r.controller = name;
  r.episodes.assign(episodes, EpisodeSummary{});
  for (int i = 0; i < episodes; ++i) r.episodes[i].draw = env.episode_draw(i);
  std::vector<AvLog> av_logs(record_fields ? episodes : 0);
  if (record_fields) {
    r.fields.assign(episodes, EpisodeFields{});
    for (int i = 0; i < episodes; ++i) {
      const model::RoadModel& m = env.road_model(i);
      for (int j = 0; j < m.cells; ++j) r.fields[i].x_m.push_back(m.CellCentre(j));
      RecordFrame(env, i, false, 0.0, kNaN, &r.fields[i], &av_logs[i]);
    }
  }
  std::vector<double> tt(episodes, 0.0), dist(episodes, 0.0);
  StepResult step;
  const double interval_h = spec.control_interval_s / 3600.0;
  for (int k = 0; k < spec.max_episode_steps; ++k) {
    if (controller != nullptr) (*controller)(obs, episodes, spec.obs_dim, &actions);
    env.Step(actions, &step);
    obs = step.obs;
    for (int i = 0; i < episodes; ++i) {
      const EnvInfo& info = step.info[i];
      EpisodeSummary& s = r.episodes[i];
      s.throughput_veh_per_h += info.throughput_veh_per_h;
      s.speed_std_mps += info.speed_std_mps;
      tt[i] += info.travel_time_veh_h;
      dist[i] += info.distance_veh_km;
      s.queue_veh_h += info.queue_veh * interval_h;
      s.episode_return += step.reward[i];
      s.discharged_veh += info.throughput_veh_per_h * interval_h;
      if (record_fields)
        RecordFrame(env, i, controller != nullptr, info.throughput_veh_per_h, info.rho_b,
                    &r.fields[i], &av_logs[i]);
    }
    bool all_done = true;
    for (int i = 0; i < episodes; ++i)
      all_done = all_done && (step.terminated[i] || step.truncated[i] ||
                              env.episode_step(i) >= spec.max_episode_steps);
    if (all_done) break;
  }
  // Per-episode means; AV samples to the rectangular frames x avs layout.
  for (int i = 0; i < episodes; ++i) {
    EpisodeSummary& s = r.episodes[i];
    const int n = std::max(1, env.episode_step(i));
    s.throughput_veh_per_h /= n;
    s.speed_std_mps /= n;
    s.travel_time_h = tt[i];
    s.distance_km = dist[i];
    s.mean_speed_mps = tt[i] > 0.0 ? dist[i] * 1000.0 / (tt[i] * 3600.0) : 0.0;
    r.throughput_veh_per_h += s.throughput_veh_per_h / episodes;
    r.mean_speed_mps += s.mean_speed_mps / episodes;
    r.speed_std_mps += s.speed_std_mps / episodes;
    r.travel_time_h += s.travel_time_h / episodes;
    r.queue_veh_h += s.queue_veh_h / episodes;
    r.episode_return += s.episode_return / episodes;
    if (record_fields) LayoutAvs(av_logs[i], &r.fields[i]);
  }
  return r;
}

std::vector<EvalResult> RunBaseline(const EnvConfig& cfg, const control::ControllerSpec& spec,
                                    int sweep_points, int episodes, uint64_t seed, int threads,
                                    bool record_fields) {
  using control::ControllerKind;
  if (spec.kind == ControllerKind::kPolicy)
    throw InputError("controller 'policy' needs a policy (vsl evaluate --policy or --checkpoint)");
  std::vector<EvalResult> out;
  for (const control::ControllerSpec& c : ExpandController(spec, cfg, sweep_points)) {
    if (c.kind == ControllerKind::kNone) {
      out.push_back(RunEpisodes(cfg, c.name, nullptr, episodes, seed, threads, record_fields));
    } else if (c.kind == ControllerKind::kMpc) {
      // Actions are ignored; one thread (see the file comment).
      Controller ctl = [](const std::vector<float>&, int, int, std::vector<float>*) {};
      out.push_back(RunEpisodes(cfg, c.name, &ctl, episodes, seed, 1, record_fields,
                                control::TargetMode::kMpc));
    } else {
      // constant:off is the top of the range (in the "off" band, issue 26).
      const float v = static_cast<float>(c.off() ? cfg.action.High() : c.rho_b);
      Controller ctl = [v](const std::vector<float>&, int n, int, std::vector<float>* a) {
        a->assign(n, v);
      };
      out.push_back(RunEpisodes(cfg, c.name, &ctl, episodes, seed, threads, record_fields));
    }
  }
  return out;
}

void WriteEvaluationH5(const std::string& path, const std::vector<EvalResult>& results,
                       const std::string& config_toml, const std::string& policy_source) {
  util::AtomicOutput guard(path);
  io::H5File f = io::H5File::Create(guard.temp_path());
  io::WriteRootAttributes(f, config_toml);
  io::H5Table table;
  table.columns = {"controller_index", "throughput_veh_per_h", "mean_speed_mps", "speed_std_mps",
                   "travel_time_h",    "queue_veh_h",          "episode_return"};
  std::string names;
  for (size_t c = 0; c < results.size(); ++c) {
    const EvalResult& r = results[c];
    const std::string g = "/" + control::ControllerSpec{{}, 0.0, r.controller}.tag();
    f.CreateGroup(g);
    f.WriteStringAttr(g, "controller", r.controller);
    for (size_t k = 0; k < r.fields.size(); ++k) {
      const EpisodeFields& e = r.fields[k];
      const EpisodeSummary& s = r.episodes[k];
      const std::string eg = g + "/episode_" + std::to_string(k);
      io::FieldRecord fr;
      fr.cells = e.cells();
      fr.avs = static_cast<int>(e.av_ids.size());
      fr.x = e.x_m;
      fr.t = e.t_s;
      fr.density = e.density;
      fr.speed = e.speed;
      fr.av_position = e.av_position;
      fr.av_speed = e.av_speed;
      fr.inflow = e.cum_inflow;
      fr.outflow = e.cum_outflow;
      fr.queue = e.queue;
      io::WriteFieldRecord(f, eg, fr);
      f.WriteDataset2D(eg + "/target_speed", e.target_speed, e.t_s.size(), e.x_m.size(), "m/s");
      f.WriteInt64Dataset1D(eg + "/av/id", e.av_ids, "");
      f.WriteDataset1D(eg + "/throughput", e.throughput_veh_per_h, "veh/h");
      f.WriteDataset1D(eg + "/rho_b", e.rho_b, "veh/m");
      if (!e.zone_severity.empty()) {  // planner.zone_inputs
        f.WriteDataset1D(eg + "/zone_severity", e.zone_severity, "1");
        f.WriteDataset1D(eg + "/zone_capacity", e.zone_capacity, "veh/s");
      }
      f.WriteDoubleAttr(eg, "throughput_veh_per_h", s.throughput_veh_per_h);
      f.WriteDoubleAttr(eg, "mean_speed_mps", s.mean_speed_mps);
      f.WriteDoubleAttr(eg, "speed_std_mps", s.speed_std_mps);
      f.WriteDoubleAttr(eg, "travel_time_h", s.travel_time_h);
      f.WriteDoubleAttr(eg, "demand_level", s.draw.demand_level);
      f.WriteDoubleAttr(eg, "demand_shift_s", s.draw.demand_shift_s);
      f.WriteDoubleAttr(eg, "severity", s.draw.severity);
      f.WriteDoubleAttr(eg, "initial_density_veh_per_m", s.draw.initial_density_veh_per_m);
    }
    table.rows.push_back({static_cast<double>(c), r.throughput_veh_per_h, r.mean_speed_mps,
                          r.speed_std_mps, r.travel_time_h, r.queue_veh_h, r.episode_return});
    names += (c ? "," : "") + r.controller;
  }
  f.WriteTable("/summary", table);
  f.WriteStringAttr("/summary", "controllers", names);
  if (!policy_source.empty()) f.WriteStringAttr("/", "policy", policy_source);
  f.Close();
  guard.Commit();
}

std::string FormatEvalLine(const EvalResult& r) {
  return "controller=" + r.controller + " throughput_veh_per_h=" + Fmt(r.throughput_veh_per_h) +
         " mean_speed_mps=" + Fmt(r.mean_speed_mps) + " speed_std_mps=" + Fmt(r.speed_std_mps) +
         " travel_time_h=" + Fmt(r.travel_time_h);
}

BaselineGain MeasureBaselineGain(const EnvConfig& cfg, int sweep_points, int episodes,
                                 uint64_t seed, int threads) {
  BaselineGain g;
  g.none = RunBaseline(cfg, control::ParseController("none", "baseline"), 0, episodes, seed,
                       threads, false)[0];
  g.sweep = RunBaseline(cfg, control::ParseController("sweep", "baseline"), sweep_points, episodes,
                        seed, threads, false);
  for (size_t k = 0; k < g.sweep.size(); ++k)
    if (g.best < 0 || g.sweep[k].throughput_veh_per_h > g.sweep[g.best].throughput_veh_per_h)
      g.best = static_cast<int>(k);
  const EvalResult& b = g.sweep[g.best];
  g.throughput_gain_pct = 100.0 * (b.throughput_veh_per_h / g.none.throughput_veh_per_h - 1.0);
  g.speed_std_change_pct = 100.0 * (b.speed_std_mps / g.none.speed_std_mps - 1.0);
  return g;
}

namespace {

bool IsSweepConstant(const std::string& name) {
  return name.rfind("constant:", 0) == 0 && name != control::kConstantOffName;
}

const EvalResult* Best(const std::vector<EvalResult>& rs) {
  const EvalResult* b = nullptr;
  for (const EvalResult& r : rs)
    if (IsSweepConstant(r.controller) && (!b || r.throughput_veh_per_h > b->throughput_veh_per_h))
      b = &r;
  return b;
}

std::string Pct(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.4f", v);
  return buf;
}

}  // namespace

EvaluationSummary SummarizeEvaluation(const std::vector<EvalResult>& results,
                                      const std::vector<EvalResult>& train_sweep,
                                      uint64_t train_seed, int train_episodes) {
  EvaluationSummary s;
  for (const EvalResult& r : results) {
    if (r.controller == "none") s.none = &r;
    if (r.controller == control::kConstantOffName) s.off = &r;
    if (r.controller == "policy") s.policy = &r;
  }
  s.best_in_sample = Best(results);
  if (const EvalResult* t = Best(train_sweep)) {
    s.train_pick_name = t->controller;
    s.train_pick_train_throughput_veh_per_h = t->throughput_veh_per_h;
    s.train_seed = train_seed;
    s.train_episodes = train_episodes;
    for (const EvalResult& r : results)
      if (r.controller == t->controller) s.train_pick = &r;
  }
  return s;
}

std::vector<std::string> FormatSummaryLines(const EvaluationSummary& s) {
  std::vector<std::string> out;
  char buf[512];
  auto rel = [](const EvalResult* a, const EvalResult* b, bool metric_std) {
    return 100.0 * (metric_std ? a->speed_std_mps / b->speed_std_mps - 1.0
                               : a->throughput_veh_per_h / b->throughput_veh_per_h - 1.0);
  };
  if (s.none && s.best_in_sample) {
    std::snprintf(buf, sizeof(buf),
                  "# best constant %s: throughput %+.2f%% vs none, speed std %+.2f%%",
                  s.best_in_sample->controller.c_str(), rel(s.best_in_sample, s.none, false),
                  rel(s.best_in_sample, s.none, true));
    out.push_back(buf);
  }
  if (!s.train_pick_name.empty()) {
    std::snprintf(buf, sizeof(buf),
                  "# constant picked on training seeds %llu..%llu (%d episodes): %s (%.6g veh/h "
                  "there)",
                  static_cast<unsigned long long>(s.train_seed),
                  static_cast<unsigned long long>(s.train_seed + s.train_episodes - 1),
                  s.train_episodes, s.train_pick_name.c_str(),
                  s.train_pick_train_throughput_veh_per_h);
    std::string line = buf;
    if (s.train_pick && s.none) {
      std::snprintf(buf, sizeof(buf), "; held out: throughput %.6g veh/h, %+.2f%% vs none",
                    s.train_pick->throughput_veh_per_h, rel(s.train_pick, s.none, false));
      line += buf;
    }
    out.push_back(line);
  }
  if (s.none && s.off) {
    std::snprintf(buf, sizeof(buf), "# constant:off: throughput %+.2f%% vs none, speed std %+.2f%%",
                  rel(s.off, s.none, false), rel(s.off, s.none, true));
    out.push_back(buf);
  }
  if (s.policy && s.none) {
    std::snprintf(buf, sizeof(buf), "# policy: throughput %+.2f%% vs none",
                  rel(s.policy, s.none, false));
    std::string line = buf;
    if (s.best_in_sample) {
      std::snprintf(
          buf, sizeof(buf), ", %.2f%% of the best constant",
          100.0 * s.policy->throughput_veh_per_h / s.best_in_sample->throughput_veh_per_h);
      line += buf;
    }
    if (s.train_pick) {
      std::snprintf(buf, sizeof(buf), ", %.2f%% of the constant picked on training seeds",
                    100.0 * s.policy->throughput_veh_per_h / s.train_pick->throughput_veh_per_h);
      line += buf;
    }
    out.push_back(line);
  }
  return out;
}

std::string FormatSummaryCsv(const std::vector<EvalResult>& results,
                             const std::vector<EvalResult>& train_sweep,
                             const EvaluationSummary& s) {
  std::ostringstream os;
  os << "controller,throughput_veh_per_h,mean_speed_mps,speed_std_mps,travel_time_h,"
        "throughput_vs_none_pct,pct_of_best_constant_in_sample,"
        "pct_of_constant_picked_on_training_seeds,picked_on_training\n";
  for (const EvalResult& r : results) {
    os << r.controller << ',' << Fmt(r.throughput_veh_per_h) << ',' << Fmt(r.mean_speed_mps) << ','
       << Fmt(r.speed_std_mps) << ',' << Fmt(r.travel_time_h) << ',';
    if (s.none) os << Pct(100.0 * (r.throughput_veh_per_h / s.none->throughput_veh_per_h - 1.0));
    os << ',';
    if (s.best_in_sample)
      os << Pct(100.0 * r.throughput_veh_per_h / s.best_in_sample->throughput_veh_per_h);
    os << ',';
    if (s.train_pick)
      os << Pct(100.0 * r.throughput_veh_per_h / s.train_pick->throughput_veh_per_h);
    os << ',' << (r.controller == s.train_pick_name ? 1 : 0) << '\n';
  }
  for (const EvalResult& r : train_sweep)
    os << "train:" << r.controller << ',' << Fmt(r.throughput_veh_per_h) << ",,,,,,,"
       << (r.controller == s.train_pick_name ? 1 : 0) << '\n';
  return os.str();
}

}  // namespace vsl::envs
