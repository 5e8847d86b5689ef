// The vectorized buffer-design environment; see traffic_env.h for the step, the
// observation, the reward and the AV insertion rule.
#include "envs/traffic_env.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>

#include "src/model/dynamic_zone.h"
#include "src/model/flux.h"
#include "src/model/segment_measurement.h"
#include "src/util/random.h"

namespace vsl::envs {
namespace {

// The solver's law of an AV from [av] (env_config.h AvOptions::passing): with passing =
// false the AV is the alpha = 0 shock (zero flux relative to it) of the alpha scheme.
void SetAvLaw(const AvOptions& o, model::AvState* av) {
  av->alpha = o.passing ? o.alpha : 0.0;
  av->law = o.passing ? o.law : model::AvLaw::kAlpha;
  av->jam_spacing_m = o.jam_spacing_m;
  av->time_headway_s = o.time_headway_s;
}

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr char kMagic[] = "VSLTENV2";

EnvSpec MakeSpec(const EnvConfig& cfg) {
  cfg.Validate();
  EnvSpec s;
  s.obs_dim = static_cast<int>(cfg.observation.memory.Dim(cfg.ObservationRowWidth()));
  s.obs_snapshots = cfg.observation.memory.snapshots;
  s.obs_actions = cfg.observation.memory.actions;
  s.obs_positions_m = cfg.observation.offsets_m;
  s.action_low = cfg.action.rho_b_min_veh_per_m;
  s.action_high = cfg.action.High();  // rho_b_max (+ the "off" band, issue 26)
  s.max_episode_steps = cfg.MaxEpisodeSteps();
  s.control_interval_s = cfg.control.interval_s;
  s.reward_scale = cfg.reward.scale;
  s.autoreset = AutoresetMode::kSameStep;
  return s;
}

void WriteRng(std::ostream& os, const std::mt19937_64& g) {
  std::ostringstream s;
  s << g;
  state_io::WriteString(os, s.str());
}
void ReadRng(std::istream& is, std::mt19937_64* g) {
  std::istringstream s(state_io::ReadString(is));
  s >> *g;
  if (!s) throw std::runtime_error("LoadState: corrupt RNG state");
}

// gaps: the density channel's gap_m too (absent without it: the old layout). The ids are
// written as the decimal strings they were before pings held keys (the same bytes).
void WritePings(std::ostream& os, const std::vector<control::Ping>& pings,
                const std::vector<int64_t>& ids, bool gaps) {
  state_io::Write<uint64_t>(os, pings.size());
  char digits[24];
  for (std::size_t k = 0; k < pings.size(); ++k) {
    const control::Ping& p = pings[k];
    state_io::WriteString(
        os, std::string(digits, std::to_chars(digits, digits + sizeof(digits), ids[k]).ptr));
    state_io::Write(os, p.time_s);
    state_io::Write(os, p.position_m);
    state_io::Write<int32_t>(os, p.lane);
    state_io::Write(os, p.speed_mps);
    if (gaps) state_io::Write(os, p.gap_m);
  }
}
void ReadPings(std::istream& is, std::vector<control::Ping>* pings, std::vector<int64_t>* ids,
               bool gaps) {
  const uint64_t n = state_io::Read<uint64_t>(is);
  if (n > (uint64_t{1} << 24)) throw std::runtime_error("LoadState: corrupt ping buffer");
  pings->resize(n);
  ids->resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    control::Ping& p = (*pings)[k];
    const std::string id = state_io::ReadString(is);
    int64_t& num = (*ids)[k];
    const auto [end, ec] = std::from_chars(id.data(), id.data() + id.size(), num);
    if (ec != std::errc() || end != id.data() + id.size() || num < 0)
      throw std::runtime_error("LoadState: corrupt ping id");
    p.vehicle_id = control::VehicleKey::OfNumber(num);
    p.time_s = state_io::Read<double>(is);
    p.position_m = state_io::Read<double>(is);
    p.lane = state_io::Read<int32_t>(is);
    p.speed_mps = state_io::Read<double>(is);
    if (gaps) p.gap_m = state_io::Read<double>(is);
  }
}

// zone: the zone inputs' running sums too (absent without them: the old layout).
void WritePipelineState(std::ostream& os, const control::ControlPipeline::State& s, bool zone) {
  state_io::Write<uint64_t>(os, s.history.size());
  for (size_t l = 0; l < s.history.size(); ++l) {
    state_io::Write<uint64_t>(os, s.history[l].size());
    for (const design::FrontierSnapshot& f : s.history[l]) {
      state_io::Write(os, f.time_s);
      state_io::WriteVec(os, f.frontiers);
    }
    state_io::Write<uint64_t>(os, s.tracker_updates[l]);
  }
  state_io::Write<uint8_t>(os, s.last_time_s ? 1 : 0);
  state_io::Write(os, s.last_time_s.value_or(0.0));
  state_io::Write<uint64_t>(os, s.updates);
  if (zone) {
    state_io::WriteVec(os, s.zone_sums);
    state_io::Write<uint8_t>(os, s.zone_last_now_s ? 1 : 0);
    state_io::Write(os, s.zone_last_now_s.value_or(0.0));
  }
}
void ReadPipelineState(std::istream& is, control::ControlPipeline::State* s, bool zone) {
  const uint64_t lanes = state_io::Read<uint64_t>(is);
  if (lanes > 64) throw std::runtime_error("LoadState: corrupt pipeline state");
  s->history.assign(lanes, {});
  s->tracker_updates.assign(lanes, 0);
  for (uint64_t l = 0; l < lanes; ++l) {
    const uint64_t n = state_io::Read<uint64_t>(is);
    if (n > 1024) throw std::runtime_error("LoadState: corrupt frontier history");
    s->history[l].resize(n);
    for (design::FrontierSnapshot& f : s->history[l]) {
      f.time_s = state_io::Read<double>(is);
      state_io::ReadVec(is, &f.frontiers);
    }
    s->tracker_updates[l] = state_io::Read<uint64_t>(is);
  }
  const bool has_time = state_io::Read<uint8_t>(is) != 0;
  const double t = state_io::Read<double>(is);
  s->last_time_s = has_time ? std::optional<double>(t) : std::nullopt;
  s->updates = state_io::Read<uint64_t>(is);
  if (zone) {
    state_io::ReadVec(is, &s->zone_sums);
    if (s->zone_sums.size() != lanes) throw std::runtime_error("LoadState: corrupt zone sums");
    const bool has_now = state_io::Read<uint8_t>(is) != 0;
    const double now = state_io::Read<double>(is);
    s->zone_last_now_s = has_now ? std::optional<double>(now) : std::nullopt;
  }
}

}  // namespace

TrafficVecEnv::TrafficVecEnv(EnvConfig cfg, int num_envs, int threads)
    : VecEnvBase(MakeSpec(cfg), num_envs, threads), cfg_(std::move(cfg)) {
  pipe_opts_ = cfg_.PipelineOptions();
  latency_steps_ = cfg_.LatencySteps();
  substeps_ = cfg_.SubstepsPerInterval();
  const model::ZoneSpec& zone = cfg_.road.zones[cfg_.BottleneckZone()];
  zone_start_m_ = zone.start_m;
  zone_end_m_ = zone.end_m;
  obs_anchor_m_ = zone_start_m_;
  for (double x : pipe_opts_.locate.known_m)
    if (x >= pipe_opts_.start_m && x <= pipe_opts_.end_m) {
      obs_anchor_m_ = x;
      break;
    }
  base_spec_ = cfg_.road;
  base_spec_.cfl = cfg_.control.cfl;
  probe_bn_ = static_cast<int>(base_spec_.probes_m.size());
  base_spec_.probes_m.push_back(zone_end_m_);
  probe_in_ = static_cast<int>(base_spec_.probes_m.size());
  base_spec_.probes_m.push_back(zone_start_m_);
  const model::RoadModel m0 = model::BuildRoadModel(base_spec_);

  const std::vector<double> seg_edges =
      model::SegmentEdges(m0.length_m, cfg_.observation.segment_length_m);
  seg_x_ = model::Centres(seg_edges);
  seg_bins_ = model::MakeCellBins(seg_edges, m0.dx, m0.cells);
  grid_x_ = pipe_opts_.Grid();
  grid_bins_ = model::MakeCellBins(model::MidpointEdges(grid_x_, m0.length_m), m0.dx, m0.cells);
  const int ng = static_cast<int>(grid_x_.size());
  cell_grid_k_.resize(m0.cells);
  cell_grid_w_.resize(m0.cells);
  for (int j = 0; j < m0.cells; ++j) {
    const double c = m0.CellCentre(j);
    if (ng == 1 || c <= grid_x_.front()) {
      cell_grid_k_[j] = 0;
      cell_grid_w_[j] = 0.0;
    } else if (c >= grid_x_.back()) {
      cell_grid_k_[j] = ng - 2;
      cell_grid_w_[j] = 1.0;
    } else {
      const int k =
          static_cast<int>(std::upper_bound(grid_x_.begin(), grid_x_.end(), c) - grid_x_.begin()) -
          1;
      cell_grid_k_[j] = k;
      cell_grid_w_[j] = (c - grid_x_[k]) / (grid_x_[k + 1] - grid_x_[k]);
    }
  }
  const ObservationOptions& ob = cfg_.observation;
  if (ob.predictor != "none") {
    // The file is loaded by the command (no LibTorch here); its contract must fit this env.
    if (!ob.predictor_impl)
      throw KeyError("observation.predictor", "'" + ob.predictor +
                                                  "' is set, but this command does not load TSE "
                                                  "predictors (vsl evaluate does); use \"none\"");
    const tse::SpeedPredictor& p = *ob.predictor_impl;
    const std::vector<double>& px = p.segment_positions_m();
    bool same = px.size() == seg_x_.size();
    for (size_t k = 0; same && k < px.size(); ++k) same = std::abs(px[k] - seg_x_[k]) <= 1e-6;
    if (!same)
      throw KeyError("observation.predictor",
                     ob.predictor + ": segment_position_m (" + std::to_string(px.size()) +
                         " segments) does not match the env's " + std::to_string(seg_x_.size()) +
                         " segment centres (road.length_m, observation.segment_length_m)");
    if (std::abs(p.step_s() - cfg_.control.interval_s) > 1e-9)
      throw KeyError(
          "observation.predictor",
          ob.predictor + ": step_s = " + FormatValue(p.step_s()) +
              " must equal control.interval_s = " + FormatValue(cfg_.control.interval_s));
    if (std::abs(p.horizon_s() - ob.latency_s) > 1e-9)
      throw KeyError("observation.latency_s",
                     "value " + FormatValue(ob.latency_s) + " must equal the horizon_s = " +
                         FormatValue(p.horizon_s()) + " of the predictor " + ob.predictor);
    predictor_ = &p;
    history_len_ = std::max(1, p.history_steps());
  }

  envs_.reserve(num_envs);
  for (int i = 0; i < num_envs; ++i) {
    envs_.emplace_back(MakePipeline());
    Env& e = envs_.back();
    e.seg.resize(seg_x_.size());
    e.grid_rho.resize(ng);
    e.snap.position_m = seg_x_;
    e.snap.speed_mps.resize(seg_x_.size());
    e.snap.source = "env TSE snapshot";
    // The ring holds whole rows (the speeds, the densities, the zone inputs).
    e.memory = control::ObservationMemory(ob.memory, cfg_.ObservationRowWidth());
    if (predictor_) {
      e.predicted.resize(seg_x_.size());
      e.predict_rows.resize(static_cast<size_t>(history_len_));
    }
  }
}

control::ControlPipeline TrafficVecEnv::MakePipeline() const {
  return control::ControlPipeline(pipe_opts_, target_mode_, cfg_.observation.offsets_m);
}

void TrafficVecEnv::SetTargetMode(control::TargetMode m) {
  if (m == target_mode_) return;
  target_mode_ = m;
  for (Env& e : envs_) e.pipeline = MakePipeline();
}

int TrafficVecEnv::LatencySlot(const Env& e) const {
  const int n = static_cast<int>(e.history.size());  // latency_steps_ + history_len_
  return (e.history_head - latency_steps_ + n) % n;
}

const std::vector<double>& TrafficVecEnv::ObservedSegments(const Env& e) const {
  return predictor_ ? e.predicted : e.history[LatencySlot(e)];
}

void TrafficVecEnv::Predict(Env& e) const {
  if (!predictor_) return;
  const int n = static_cast<int>(e.history.size());
  const int newest = LatencySlot(e);
  for (int k = 0; k < history_len_; ++k)
    e.predict_rows[k] = e.history[(newest - (history_len_ - 1 - k) + 2 * n) % n].data();
  // Time of day of the newest delayed snapshot (the padded start of an episode reads t = 0).
  const double t = std::max(0.0, e.data.t - cfg_.observation.latency_s);
  const double tod = std::fmod(cfg_.observation.day_start_s + t, 86400.0);
  predictor_->Predict(e.predict_rows.data(), tod, e.predicted.data());
}

const std::vector<double>& TrafficVecEnv::measured_segment_speeds(int i) const {
  return envs_[i].history[envs_[i].history_head];
}
const std::vector<double>& TrafficVecEnv::observed_segment_speeds(int i) const {
  return ObservedSegments(envs_[i]);
}

double TrafficVecEnv::DemandRate(int i, double t) const {
  const EpisodeDraw& d = envs_[i].draw;
  return d.demand_level * cfg_.demand.Rate(t - d.demand_shift_s);
}

model::RoadSpec TrafficVecEnv::EpisodeSpec(double severity) const {
  model::RoadSpec s = base_spec_;
  s.zones[cfg_.BottleneckZone()].law = cfg_.ZoneLawAtSeverity(severity);
  return s;
}

void TrafficVecEnv::Measure(Env& e) {
  const model::RoadModel& m = e.model;
  const model::RoadData& d = e.data;
  // The one segment measurement and noise rule (src/model/segment_measurement.h): noisy
  // speeds clipped to what the planner accepts as a speed reading.
  model::SegmentMeasurement sm;
  sm.space_mean = cfg_.observation.segment_speed == SegmentSpeed::kSpaceMean;
  sm.noise_std_mps = cfg_.observation.noise_std_mps;
  sm.max_speed_mps = pipe_opts_.max_speed_mps;
  model::MeasureSegments(m, d, seg_bins_, sm, e.noise_rng, e.seg.data());
  e.history_head = (e.history_head + 1) % static_cast<int>(e.history.size());
  e.history[e.history_head] = e.seg;
  Predict(e);
}

void TrafficVecEnv::RecordPings(Env& e) {
  const model::RoadData& d = e.data;
  const int lane = pipe_opts_.lane_nums.front();
  for (const model::AvState& a : d.avs) {
    if (!a.on_road) continue;
    // The key of the decimal id, cached per AV (ids count up from 0 in each episode; an id
    // outside the cache's range, from a foreign state, is hashed each time).
    constexpr int64_t kCachedIds = int64_t{1} << 20;
    control::Ping& p = e.pings.emplace_back();
    e.ping_ids.push_back(a.id);
    if (a.id >= 0 && a.id < kCachedIds) {
      const size_t idx = static_cast<size_t>(a.id);
      while (e.av_keys.size() <= idx)
        e.av_keys.push_back(control::VehicleKey::OfNumber(static_cast<int64_t>(e.av_keys.size())));
      p.vehicle_id = e.av_keys[idx];
    } else {
      p.vehicle_id = control::VehicleKey::OfNumber(a.id);
    }
    p.time_s = d.t;
    p.position_m = a.position_m;
    p.lane = lane;
    p.speed_mps = std::min(a.speed_mps, pipe_opts_.max_speed_mps);
    if (PingGaps()) p.gap_m = SimulatedGap(e, a.position_m);
  }
}

double TrafficVecEnv::SimulatedGap(Env& e, double x) {
  // The local density at the AV (its cell), with the spread of one gap around it; the gap
  // that spacing implies (control::DensityOfGap inverted, so the planner reads k back).
  const model::RoadModel& m = e.model;
  const int j = std::clamp(static_cast<int>(x / m.dx), 0, m.cells - 1);
  const double noise = cfg_.observation.gap_noise_rel;
  double k = e.data.rho[j];
  if (noise > 0.0) k *= 1.0 + noise * StandardNormal(e.noise_rng);
  const double gap = pipe_opts_.lanes_per_profile / std::max(k, 1e-9) - pipe_opts_.vehicle_length_m;
  if (!(gap <= pipe_opts_.max_gap_m)) return std::numeric_limits<double>::quiet_NaN();
  return std::max(0.0, gap);
}

void TrafficVecEnv::Observe(Env& e, float* obs) {
  const double now = e.data.t;
  // The pings of the fusion window (the pipeline filters by the window again).
  const double t0 = now - pipe_opts_.fusion_window_s;
  // Stable compaction (std::remove_if's), of the pings and their ids together.
  size_t kept = 0;
  for (size_t k = 0; k < e.pings.size(); ++k) {
    if (e.pings[k].time_s < t0) continue;
    e.pings[kept] = e.pings[k];
    e.ping_ids[kept++] = e.ping_ids[k];
  }
  e.pings.resize(kept);
  e.ping_ids.resize(kept);
  e.snap.time_s = now - cfg_.observation.latency_s;
  const std::vector<double>& seg = ObservedSegments(e);
  std::copy(seg.begin(), seg.end(), e.snap.speed_mps.begin());
  const std::vector<double>* density = nullptr;
  if (cfg_.observation.density_source == DensitySource::kModel) {
    for (int k = 0; k < grid_bins_.bins(); ++k)
      e.grid_rho[k] = grid_bins_.Average(k, e.data.rho.data());
    density = &e.grid_rho;
  }
  e.pipeline.SaveState(&e.before);
  e.pipeline.Observe(e.snap, e.pings, now, &e.plan, density);
  if (obs == nullptr) return;  // LoadState's replay: the memory was restored as saved
  const control::LanePlan& L = e.plan.lanes.front();
  const size_t dim = cfg_.observation.offsets_m.size();
  // With memory the plain row goes into the ring and obs is the stacked row (the planner's
  // control::MemoryPolicy builds the same row from the same values).
  const bool memory = cfg_.observation.memory.on();
  const bool with_density = cfg_.observation.density_channel;
  const bool with_zone = pipe_opts_.zone_inputs.enabled;
  const size_t zone_at = with_density ? 2 * dim : dim;  // the zone inputs follow (pipeline.h)
  if (memory) e.obs_row.resize(zone_at + (with_zone ? control::kZoneInputs : 0));
  float* row = memory ? e.obs_row.data() : obs;
  if (!L.sites.empty()) {
    const control::Site& site = L.sites.back();
    for (size_t k = 0; k < dim; ++k) row[k] = static_cast<float>(site.obs_mps[k]);
    if (with_density)
      for (size_t k = 0; k < dim; ++k) row[dim + k] = static_cast<float>(site.obs_density[k]);
  } else {
    e.rho_rows.resize(dim);
    e.pipeline.ObserveAt(0, obs_anchor_m_, e.rho_rows.data());
    for (size_t k = 0; k < dim; ++k) row[k] = static_cast<float>(e.rho_rows[k]);
    if (with_density) {
      e.pipeline.ObserveDensityAt(L, obs_anchor_m_, e.rho_rows.data());
      for (size_t k = 0; k < dim; ++k) row[dim + k] = static_cast<float>(e.rho_rows[k]);
    }
  }
  if (with_zone) {
    row[zone_at] = static_cast<float>(L.zone_capacity_veh_per_s);
    row[zone_at + 1] = static_cast<float>(L.zone_density_veh_per_m);
    const ZoneSource src = cfg_.observation.zone_source;
    // The oracles (env_config.h ZoneSource): the episode's zone capacity, the zone's density.
    if (src == ZoneSource::kOracle || src == ZoneSource::kOracleCapacity) {
      if (!(e.oracle_severity == e.draw.severity)) {
        const model::ZoneSpec& z = cfg_.road.zones[cfg_.BottleneckZone()];
        e.oracle_capacity =
            model::ComputeDynamicZoneCapacity(cfg_.ZoneLawAtSeverity(e.draw.severity),
                                              z.speed_limit_mps, cfg_.road.rho_max_veh_per_m)
                .metered_capacity_veh_per_s;
        e.oracle_severity = e.draw.severity;
      }
      row[zone_at] = static_cast<float>(e.oracle_capacity);
    }
    if (src == ZoneSource::kOracle || src == ZoneSource::kOracleDensity) {
      // The dynamic zone of the bottleneck: the one whose cells hold the zone's middle.
      const model::ZoneSpec& zs = cfg_.road.zones[cfg_.BottleneckZone()];
      const int mid = static_cast<int>(0.5 * (zs.start_m + zs.end_m) / e.model.dx);
      const model::RoadModel::DynamicZone* dz = &e.model.dynamic_zones.front();
      for (const model::RoadModel::DynamicZone& z : e.model.dynamic_zones)
        if (z.first_cell <= mid && mid < z.last_cell) dz = &z;
      double k = 0.0;
      for (int j = dz->first_cell; j < dz->last_cell; ++j) k += e.data.rho[j];
      row[zone_at + 1] = static_cast<float>(k / (dz->last_cell - dz->first_cell));
    }
  }
  if (memory) {
    e.memory.PushSnapshot(row);
    e.memory.Write(obs);
  }
}

void TrafficVecEnv::InsertAvs(Env& e, double admitted, double substep_s, double v_enter) {
  const double p = cfg_.av.penetration;
  const double delta = p * admitted;
  if (!(delta > 0.0)) return;
  const double a0 = e.av_accum;
  const double a1 = a0 + delta;
  const int64_t n = static_cast<int64_t>(std::floor(a1));
  e.entering.clear();
  for (int64_t k = 1; k <= n; ++k) {
    // Fraction of the substep at which the accumulator crossed k (linear in time).
    const double f = (static_cast<double>(k) - a0) / delta;
    const double elapsed = std::max(0.0, (1.0 - f) * substep_s);
    model::AvState av;
    av.position_m = std::min(v_enter * elapsed, 0.5 * e.model.length_m);
    av.max_speed_mps = kInf;
    SetAvLaw(cfg_.av, &av);
    av.on_road = true;
    av.speed_mps = v_enter;
    av.id = e.next_av_id++;
    e.entering.push_back(av);
  }
  // Entering AVs are the most upstream: inserting them at the front keeps the AV list
  // ordered by position, so the solver's per-step sort by cell sees sorted input. AV k + 1
  // goes in front of AV k (the order one insert per AV gave), in one move of the list
  // (most of the env step's memmove bytes were these inserts).
  e.data.avs.insert(e.data.avs.begin(), e.entering.rbegin(), e.entering.rend());
  e.av_accum = a1 - static_cast<double>(n);
}

void TrafficVecEnv::ResetEnv(int i, bool reseed, uint64_t seed, float* obs) {
  Env& e = envs_[i];
  if (reseed) {
    e.rng.seed(seed);
    e.noise_rng.seed(SplitMix64(seed));
  }
  const DemandOptions& dm = cfg_.demand;
  const EpisodeOptions& ep = cfg_.episode;
  EpisodeDraw& dr = e.draw;
  dr.demand_level = UniformIn(e.rng, dm.level_min, dm.level_max);
  dr.demand_shift_s = UniformIn(e.rng, -dm.time_shift_max_s, dm.time_shift_max_s);
  dr.severity = UniformIn(e.rng, ep.severity_min, ep.severity_max);
  dr.initial_density_veh_per_m =
      UniformIn(e.rng, ep.initial_density_min_veh_per_m, ep.initial_density_max_veh_per_m);
  dr.av_phase = UniformIn(e.rng, 0.0, 1.0);

  e.model = model::BuildRoadModel(EpisodeSpec(dr.severity));
  e.data = model::InitRoadData(e.model,
                               std::vector<double>(e.model.cells, dr.initial_density_veh_per_m));
  // Initial AVs: the penetration share of the initial vehicles, evenly spread.
  const int64_t n_av =
      std::llround(dr.initial_density_veh_per_m * e.model.length_m * cfg_.av.penetration);
  for (int64_t k = 0; k < n_av; ++k) {
    model::AvState av;
    av.position_m = (static_cast<double>(k) + 0.5) * e.model.length_m / static_cast<double>(n_av);
    av.max_speed_mps = kInf;
    SetAvLaw(cfg_.av, &av);
    av.on_road = true;
    const int cell = std::clamp(static_cast<int>(av.position_m / e.model.dx), 0, e.model.cells - 1);
    av.speed_mps = model::Speed(e.data.gamma[cell], e.model.rho_max, e.data.rho[cell]);
    av.id = k;
    e.data.avs.push_back(av);
  }
  e.next_av_id = n_av;
  e.av_accum = dr.av_phase;
  // Latency history: before any data arrived, every slot holds the first snapshot.
  e.history.assign(latency_steps_ + history_len_, std::vector<double>(seg_x_.size(), 0.0));
  e.history_head = 0;
  e.pipeline.Reset();
  e.memory.Reset();
  e.pings.clear();
  e.ping_ids.clear();
  Measure(e);
  for (auto& h : e.history) h = e.history[e.history_head];
  Predict(e);  // on the padded history
  e.design = design::DesignSummary{};
  e.applied_target.clear();
  e.applied_headway.clear();
  if (cfg_.observation.pings) RecordPings(e);
  Observe(e, obs);
}

void TrafficVecEnv::StepEnv(int i, double action, float* obs, float* reward, bool* terminated,
                            EnvInfo* info) {
  Env& e = envs_[i];
  model::RoadData& d = e.data;
  const model::RoadModel& m = e.model;

  // 1. Target design from the observation the agent saw: the pipeline's Design on the
  // Observe of the previous step's end, one rho_b for every site ("off" -> 0, the planner's
  // map of a policy output: control::RhoBOfAction).
  control::Plan& plan = e.plan;
  const double rho_b = control::RhoBOfAction(action, cfg_.action.OffAbove());
  e.rho_rows.assign(plan.sites(), rho_b);
  e.pipeline.Design(e.rho_rows.data(), e.rho_rows.size(), &plan);
  e.memory.PushAction(rho_b);  // a_{t-1} of the next observation
  const control::LanePlan& lane = plan.lanes.front();
  e.design = lane.design;
  const bool guard_open = lane.guard_open;  // the plan is observed again below
  e.applied_target = lane.target_mps;
  e.applied_headway = lane.max_headway;
  if (lane.mpc && lane.mpc_reused_from_lane < 0) {
    ++mpc_solves_;
    if (!lane.mpc->used()) ++mpc_fallbacks_;
  }
  if (control_enabled_) {
    d.target_speed.resize(m.cells);
    const size_t ng = grid_x_.size();
    for (int j = 0; j < m.cells; ++j) {
      const int k = cell_grid_k_[j];
      const double w = cell_grid_w_[j];
      d.target_speed[j] = ng == 1 ? e.applied_target[0]
                                  : (1.0 - w) * e.applied_target[k] + w * e.applied_target[k + 1];
    }
  } else {
    d.target_speed.clear();
  }

  // 2. Advance the interval in substeps; AV pings at the end of each.
  const double probe0 = d.cum_probe_veh[probe_bn_];
  const double tt0 = d.total_travel_time_veh_s;
  const double dist0 = d.total_distance_veh_m;
  const double t_start = d.t;
  const double sub = cfg_.control.substep_s;
  for (int s = 0; s < substeps_; ++s) {
    const double t0 = d.t;
    const double t1 = t_start + (s + 1) * sub;
    d.inflow_veh_per_s =
        e.draw.demand_level *
        cfg_.demand.Integral(t0 - e.draw.demand_shift_s, t1 - e.draw.demand_shift_s) / (t1 - t0);
    const double in0 = d.cum_inflow_veh;
    model::AdvanceTo(m, d, t1, e.ws);
    double v_enter = model::Speed(d.gamma[0], m.rho_max, d.rho[0]);
    if (!d.target_speed.empty()) v_enter = std::min(v_enter, d.target_speed[0]);
    InsertAvs(e, d.cum_inflow_veh - in0, t1 - t0, v_enter);
    if (cfg_.observation.pings) RecordPings(e);
  }
  d.avs.erase(std::remove_if(d.avs.begin(), d.avs.end(),
                             [](const model::AvState& a) { return !a.on_road; }),
              d.avs.end());

  // 3. Measurement, the pipeline's Observe and the observation.
  Measure(e);
  Observe(e, obs);

  // 4. Reward and diagnostics.
  const double interval = cfg_.control.interval_s;
  const double discharged = d.cum_probe_veh[probe_bn_] - probe0;
  info->throughput_veh_per_h = discharged / interval * 3600.0;
  *reward = static_cast<float>(info->throughput_veh_per_h * cfg_.reward.scale);
  const double dtt = d.total_travel_time_veh_s - tt0;
  const double ddist = d.total_distance_veh_m - dist0;
  info->travel_time_veh_h = dtt / 3600.0;
  info->distance_veh_km = ddist / 1000.0;
  info->mean_speed_mps = dtt > 1e-12 ? ddist / dtt : cfg_.road.speed_limit_mps;
  double sv = 0.0, svv = 0.0;
  for (int j = 0; j < m.cells; ++j) {
    const double v = model::Speed(d.gamma[j], m.rho_max, d.rho[j]);
    sv += v;
    svv += v * v;
  }
  const double mean_v = sv / m.cells;
  info->speed_std_mps = std::sqrt(std::max(0.0, svv / m.cells - mean_v * mean_v));
  info->queue_veh = d.queue_veh;
  info->rho_b = control_enabled_ && target_mode_ == control::TargetMode::kDesign
                    ? rho_b
                    : std::numeric_limits<double>::quiet_NaN();
  info->guard_open = guard_open;
  const design::DesignStatus st = e.design.status;
  info->bottleneck_found = st != design::DesignStatus::kNoBottleneck &&
                           st != design::DesignStatus::kOutsideGrid &&
                           st != design::DesignStatus::kNoQueue;
  info->x_bn_m = st == design::DesignStatus::kNoBottleneck ? 0.0 : e.design.x_bn_m;
  const bool applied = control_enabled_ && e.design.has_buffer();
  info->buffer_length_m = applied ? e.design.buffer_length_m : 0.0;
  info->buffer_speed_mps = applied ? e.design.buffer_speed_mps : 0.0;
  const double q_term = cfg_.episode.terminate_on_queue_veh;
  *terminated = q_term > 0.0 && d.queue_veh >= q_term;
}

// ---------------------------------------------------------------------------------------
// State: everything that influences future steps, in a fixed binary layout.

std::string TrafficVecEnv::SaveState() const {
  using namespace state_io;
  std::ostringstream os(std::ios::binary);
  WriteRaw(os, kMagic, sizeof(kMagic));
  SaveBase(os);
  Write<int32_t>(os, static_cast<int32_t>(seg_x_.size()));
  Write<int32_t>(os, latency_steps_);
  Write<uint8_t>(os, control_enabled_ ? 1 : 0);
  Write<uint8_t>(os, target_mode_ == control::TargetMode::kMpc ? 1 : 0);
  for (const Env& e : envs_) {
    Write(os, e.draw);
    WriteRng(os, e.rng);
    WriteRng(os, e.noise_rng);
    Write(os, e.av_accum);
    Write(os, e.next_av_id);
    const model::RoadData& d = e.data;
    Write(os, d.t);
    WriteVec(os, d.rho);
    WriteVec(os, d.gamma);
    WriteVec(os, d.avs);
    WriteVec(os, d.target_speed);
    Write(os, d.inflow_veh_per_s);
    Write(os, d.queue_veh);
    Write(os, d.cum_demand_veh);
    Write(os, d.cum_inflow_veh);
    Write(os, d.cum_outflow_veh);
    WriteVec(os, d.cum_probe_veh);
    Write(os, d.total_travel_time_veh_s);
    Write(os, d.total_distance_veh_m);
    Write(os, d.steps);
    Write<uint64_t>(os, e.history.size());
    for (const auto& h : e.history) WriteVec(os, h);
    Write<int32_t>(os, e.history_head);
    WritePipelineState(os, e.before, pipe_opts_.zone_inputs.enabled);
    WritePings(os, e.pings, e.ping_ids, PingsCarryGaps());
    Write(os, e.design);
    WriteVec(os, e.applied_target);
    WriteVec(os, e.applied_headway);
    if (cfg_.observation.memory.on()) {  // absent without memory: the old layout
      WriteVec(os, e.memory.snapshots());
      WriteVec(os, e.memory.actions());
      Write<uint8_t>(os, e.memory.empty() ? 0 : 1);
    }
  }
  return os.str();
}

void TrafficVecEnv::LoadState(const std::string& bytes) {
  using namespace state_io;
  std::istringstream is(bytes, std::ios::binary);
  char magic[sizeof(kMagic)];
  ReadRaw(is, magic, sizeof(magic));
  if (std::string(magic, sizeof(magic)) != std::string(kMagic, sizeof(kMagic)))
    throw std::runtime_error("LoadState: not a TrafficVecEnv state");
  LoadBase(is);
  if (Read<int32_t>(is) != static_cast<int32_t>(seg_x_.size()) ||
      Read<int32_t>(is) != latency_steps_)
    throw std::runtime_error("LoadState: state was saved with a different configuration");
  control_enabled_ = Read<uint8_t>(is) != 0;
  SetTargetMode(Read<uint8_t>(is) != 0 ? control::TargetMode::kMpc : control::TargetMode::kDesign);
  for (Env& e : envs_) {
    e.draw = Read<EpisodeDraw>(is);
    ReadRng(is, &e.rng);
    ReadRng(is, &e.noise_rng);
    e.av_accum = Read<double>(is);
    e.next_av_id = Read<int64_t>(is);
    e.model = model::BuildRoadModel(EpisodeSpec(e.draw.severity));
    model::RoadData& d = e.data;
    d = model::RoadData{};
    d.t = Read<double>(is);
    ReadVec(is, &d.rho);
    ReadVec(is, &d.gamma);
    ReadVec(is, &d.avs);
    ReadVec(is, &d.target_speed);
    d.inflow_veh_per_s = Read<double>(is);
    d.queue_veh = Read<double>(is);
    d.cum_demand_veh = Read<double>(is);
    d.cum_inflow_veh = Read<double>(is);
    d.cum_outflow_veh = Read<double>(is);
    ReadVec(is, &d.cum_probe_veh);
    d.total_travel_time_veh_s = Read<double>(is);
    d.total_distance_veh_m = Read<double>(is);
    d.steps = Read<int64_t>(is);
    if (static_cast<int>(d.rho.size()) != e.model.cells ||
        static_cast<int>(d.gamma.size()) != e.model.cells ||
        d.cum_probe_veh.size() != e.model.probe_faces.size())
      throw std::runtime_error("LoadState: road state does not match the configuration");
    const uint64_t nh = Read<uint64_t>(is);
    if (nh != static_cast<uint64_t>(latency_steps_ + history_len_))
      throw std::runtime_error("LoadState: corrupt latency history");
    e.history.resize(nh);
    for (auto& h : e.history) {
      ReadVec(is, &h);
      if (h.size() != seg_x_.size()) throw std::runtime_error("LoadState: corrupt snapshot");
    }
    e.history_head = Read<int32_t>(is);
    if (e.history_head < 0 || e.history_head >= static_cast<int>(nh))
      throw std::runtime_error("LoadState: corrupt history head");
    ReadPipelineState(is, &e.before, pipe_opts_.zone_inputs.enabled);
    ReadPings(is, &e.pings, &e.ping_ids, PingsCarryGaps());
    e.design = Read<design::DesignSummary>(is);
    ReadVec(is, &e.applied_target);
    ReadVec(is, &e.applied_headway);
    if (cfg_.observation.memory.on()) {
      std::vector<float> snaps, acts;
      ReadVec(is, &snaps);
      ReadVec(is, &acts);
      const bool seen = Read<uint8_t>(is) != 0;
      try {
        e.memory.Restore(snaps, acts, seen);
      } catch (const std::invalid_argument&) {
        throw std::runtime_error("LoadState: corrupt observation memory");
      }
    }
    e.ws = model::Workspace{};
    // Replay the last Observe from the tracker state before it: the same plan as saved.
    try {
      e.pipeline.Restore(e.before);
    } catch (const InputError& err) {
      throw std::runtime_error(std::string("LoadState: corrupt pipeline state: ") + err.what());
    }
    Predict(e);
    Observe(e, nullptr);
  }
}

}  // namespace vsl::envs
