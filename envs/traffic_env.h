// The vectorized buffer-design environment (paper, section "Buffer Design", MDP paragraph):
// N independent I-24-like corridors, each a PDE-ODE road (src/model) with a dynamic
// bottleneck zone, driven by a randomized morning-peak demand, with AVs entering at the
// penetration rate. The AVs' targets come from the control layer's pipeline
// (src/control/pipeline.h), the same code and the same calls as the deployed `vsl plan`:
// the env trains on what the deployed planner sees. One step = one control interval
// (control.interval_s):
//
//  1. action rho_b (veh/m), clipped to [action.rho_b_min, action.rho_b_max] (VecEnvBase),
//     given to ControlPipeline::Design for every site of the last Observe (one action for
//     all sites: the agent observes the primary one) -> target u and ACC gap on the
//     planner grid (0, grid_step, ..., length) -> linearly interpolated to the cell
//     centres -> RoadData::target_speed (AVs drive at V = min(max_speed, u));
//  2. the solver advances the interval in substeps (control.substep_s): on each substep
//     the inflow is the exact mean of the episode's demand over the substep, and AVs are
//     inserted at the upstream end (see below); with observation.pings every AV on the
//     road pings (position, speed) at the end of every substep; AVs that left are dropped;
//  3. measurement: segment speeds of the model state (observation.segment_speed), plus
//     Gaussian noise, pushed into a per-env history; the TSE snapshot is the one
//     observation.latency_s old, stamped with its measurement time (with
//     observation.predictor: the TSE predictor's forecast of the segment speeds latency_s
//     ahead of the last history_steps delayed snapshots, src/tse/predictor.h, as `vsl plan
//     --tse-predictor` does); ControlPipeline::Observe(snapshot, pings of the fusion window,
//     now = t[, the model's cell densities on the grid with observation.density_source =
//     "model"]); obs = the primary site's observation (the smoothed fused speed at x_bn +
//     observation.offsets_m), or, with no site, the same at the first known head or the
//     zone's upstream end. Units: m/s. With observation.density_channel the AVs' pings
//     carry the gap of their cell's density (SimulatedGap) and the row is the speeds, then
//     the densities at the same offsets (veh/m); with planner.zone_inputs the AVs report
//     gaps too and the row ends with the zone inputs (q_cap_hat, rho_zone; src/control/
//     zone_estimate.h); with observation memory the obs is the
//     stacked row of src/control/observation_memory.h (the ring follows the primary site).
//  4. reward = vehicles through the probe at the zone's downstream end during the
//     interval, in veh/h, times reward.scale.
//
// AV insertion: A += penetration * (admitted inflow of the substep); each time A passes an
// integer an AV enters, placed at the distance the entering traffic covered since the
// interpolated crossing time (so two AVs of one substep are not stacked). A starts at a
// random phase U[0, 1) per episode; initial AVs: round(rho_0 L penetration), evenly spread.
// Control off (SetControlEnabled(false)): no target profile at all (RoadData::target_speed
// empty, AV max speed +inf): AVs drive with the traffic; actions are ignored and
// info.rho_b is NaN. The pipeline still runs, for info.bottleneck_found.
//
// Determinism: each env has its own RNGs (episode draws and measurement noise, std::
// mt19937_64 seeded from seed + i) and its own pipeline, and is stepped by one task; results
// are bit-identical for any thread count. The roads are stepped with model::AdvanceTo per
// env inside the env's parallel loop (the same per-road code RoadBatch runs), fused with
// the per-env control work, because a RoadBatch's models are immutable and the zone law is
// re-drawn every episode. SaveState keeps the pipeline's tracker state from before the last
// Observe and the pings it fused; LoadState replays that Observe, which is deterministic.
#ifndef VSL_ENVS_TRAFFIC_ENV_H_
#define VSL_ENVS_TRAFFIC_ENV_H_

#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "envs/env_config.h"
#include "envs/vec_env_base.h"
#include "src/control/observation_memory.h"
#include "src/control/pipeline.h"
#include "src/design/buffer_design.h"
#include "src/model/grid_util.h"
#include "src/model/road.h"
#include "src/model/time_stepper.h"

namespace vsl::envs {

// Per-episode random draws of one env.
struct EpisodeDraw {
  double demand_level = 1.0;
  double demand_shift_s = 0.0;
  double severity = 1.0;
  double initial_density_veh_per_m = 0.0;
  double av_phase = 0.0;
};

class TrafficVecEnv : public VecEnvBase {
 public:
  // Validates cfg (vsl::KeyError).
  TrafficVecEnv(EnvConfig cfg, int num_envs, int threads);

  std::string SaveState() const override;
  void LoadState(const std::string& bytes) override;

  // false: AVs drive with traffic (no target speeds); see above. Default true.
  void SetControlEnabled(bool on) { control_enabled_ = on; }
  bool control_enabled() const { return control_enabled_; }
  // The pipeline's target mode: the buffer design of the action (kDesign, default) or the
  // optimal planner on the smoothed profile (kMpc, cfg.pipeline.mpc; actions are ignored,
  // gap setting gap_elsewhere). Call before Reset (it rebuilds every env's pipeline).
  void SetTargetMode(control::TargetMode m);
  control::TargetMode target_mode() const { return target_mode_; }
  int64_t mpc_solves() const { return mpc_solves_; }
  int64_t mpc_fallbacks() const { return mpc_fallbacks_; }

  const EnvConfig& config() const { return cfg_; }
  const control::ControlOptions& pipeline_options() const { return pipe_opts_; }
  const model::RoadModel& road_model(int i) const { return envs_[i].model; }
  const model::RoadData& road_data(int i) const { return envs_[i].data; }
  const EpisodeDraw& episode_draw(int i) const { return envs_[i].draw; }
  // The design applied during the last interval (or, after a reset, none yet).
  const design::DesignSummary& last_design(int i) const { return envs_[i].design; }
  // The pipeline's plan: after a step, the Observe of its end (the next Design's input)
  // with the targets of the Design the step applied.
  const control::Plan& plan(int i) const { return envs_[i].plan; }
  const control::ControlPipeline& pipeline(int i) const { return envs_[i].pipeline; }
  // The inputs of the last Observe: the TSE snapshot and the pings.
  const control::TseSnapshot& last_snapshot(int i) const { return envs_[i].snap; }
  const std::vector<control::Ping>& last_pings(int i) const { return envs_[i].pings; }
  // Their vehicle ids, the AVs' AvState::id (a ping's key is VehicleKey::OfNumber of it).
  const std::vector<int64_t>& last_ping_ids(int i) const { return envs_[i].ping_ids; }
  // The targets and ACC gaps applied during the last interval, on the planner grid.
  const std::vector<double>& applied_target(int i) const { return envs_[i].applied_target; }
  const std::vector<int>& applied_headway(int i) const { return envs_[i].applied_headway; }
  // The newest measured segment speeds (before latency) and the observed ones (the delayed
  // snapshot, or the predictor's forecast of it when observation.predictor is set).
  const std::vector<double>& segment_centres_m() const { return seg_x_; }
  const std::vector<double>& measured_segment_speeds(int i) const;
  const std::vector<double>& observed_segment_speeds(int i) const;
  const std::vector<double>& design_grid_m() const { return grid_x_; }
  // Geometry used by reward / observation.
  double zone_start_m() const { return zone_start_m_; }
  double zone_end_m() const { return zone_end_m_; }
  double obs_anchor_m() const { return obs_anchor_m_; }  // x_bn of the obs without a site
  int bottleneck_probe() const { return probe_bn_; }     // index into RoadData::cum_probe_veh
  int zone_inflow_probe() const { return probe_in_; }    // probe at the zone's upstream end
  // Episode demand (veh/s) of env i at episode time t (level and shift applied).
  double DemandRate(int i, double t) const;

 protected:
  void ResetEnv(int i, bool reseed, uint64_t seed, float* obs) override;
  void StepEnv(int i, double action, float* obs, float* reward, bool* terminated,
               EnvInfo* info) override;

 private:
  struct Env {
    model::RoadModel model;
    model::RoadData data;
    model::Workspace ws;
    std::mt19937_64 rng;
    std::mt19937_64 noise_rng;
    EpisodeDraw draw;
    double av_accum = 0.0;
    int64_t next_av_id = 0;
    std::vector<std::vector<double>> history;  // latency ring of measured segment speeds
    int history_head = 0;                      // slot of the newest snapshot
    control::ControlPipeline pipeline;
    control::ControlPipeline::State before;    // tracker state before the last Observe
    std::vector<control::Ping> pings;          // the last fusion window's pings
    std::vector<int64_t> ping_ids;             // their AV ids (AvState::id), one per ping
    std::vector<control::VehicleKey> av_keys;  // VehicleKey::OfNumber(id) by AV id, cached
    std::vector<model::AvState> entering;      // InsertAvs' scratch: one substep's new AVs
    control::ObservationMemory memory;         // observation.memory (empty layout: unused)
    // Derived (recomputed by LoadState's replay of Observe).
    control::Plan plan;
    control::TseSnapshot snap;
    design::DesignSummary design;  // applied during the last interval
    std::vector<double> applied_target;
    std::vector<int> applied_headway;
    // Scratch.
    std::vector<double> seg, grid_rho, rho_rows;
    std::vector<float> obs_row;               // the plain observation (with memory)
    std::vector<double> predicted;            // TSE forecast (observation.predictor)
    std::vector<const double*> predict_rows;  // its input rows, oldest first
    // observation.zone_source = "oracle": the zone capacity of the severity it was computed at.
    double oracle_severity = std::numeric_limits<double>::quiet_NaN();
    double oracle_capacity = 0.0;
    explicit Env(control::ControlPipeline p) : pipeline(std::move(p)) {}
  };

  model::RoadSpec EpisodeSpec(double severity) const;
  void Measure(Env& e);                   // measured snapshot -> history
  void Observe(Env& e, float* obs);       // the pipeline's Observe and the agent's obs
  void RecordPings(Env& e);               // every AV on the road, at the current time
  double SimulatedGap(Env& e, double x);  // the density channel's gap of an AV at x
  // Pings carry a gap field (the density channel or the zone inputs read gaps; the saved
  // state's ping layout), and the AVs report one (observation.gaps as well).
  bool PingsCarryGaps() const {
    return cfg_.observation.density_channel || pipe_opts_.zone_inputs.enabled;
  }
  bool PingGaps() const { return PingsCarryGaps() && cfg_.observation.gaps; }
  void InsertAvs(Env& e, double admitted, double substep_s, double target0);
  int LatencySlot(const Env& e) const;
  // The segment speeds the env acts on: the delayed snapshot or its forecast.
  const std::vector<double>& ObservedSegments(const Env& e) const;
  void Predict(Env& e) const;  // e.predicted from the delayed history (predictor only)
  control::ControlPipeline MakePipeline() const;

  EnvConfig cfg_;
  control::ControlOptions pipe_opts_;
  bool control_enabled_ = true;
  control::TargetMode target_mode_ = control::TargetMode::kDesign;
  std::atomic<int64_t> mpc_solves_{0}, mpc_fallbacks_{0};
  int latency_steps_ = 0;
  const tse::SpeedPredictor* predictor_ = nullptr;  // cfg_.observation.predictor_impl
  int history_len_ = 1;  // delayed snapshots the observation reads (predictor: its window)
  int substeps_ = 1;
  double zone_start_m_ = 0.0, zone_end_m_ = 0.0, obs_anchor_m_ = 0.0;
  int probe_bn_ = 0, probe_in_ = 0;
  model::RoadSpec base_spec_;  // cfg_.road plus the env's probes
  std::vector<double> seg_x_;
  model::CellBins seg_bins_;
  std::vector<double> grid_x_;       // the pipeline's grid
  model::CellBins grid_bins_;        // cells around each grid point (oracle density)
  std::vector<int> cell_grid_k_;     // cell -> grid piece k (target interpolation)
  std::vector<double> cell_grid_w_;  // weight of grid point k + 1
  std::vector<Env> envs_;
};

}  // namespace vsl::envs

#endif  // VSL_ENVS_TRAFFIC_ENV_H_
