// The vectorized buffer-design environment (paper, section "Buffer Design", MDP paragraph):
// N independent I-24-like corridors, each a PDE-ODE road (src/model) with a dynamic
// bottleneck zone, driven by a randomized morning-peak demand, with AVs entering at the
// penetration rate. One step = one control interval (control.interval_s):
//
//  1. action rho_b (veh/m), clipped to [action.rho_b_min, action.rho_b_max];
//  2. target design (src/design, the same code as the runtime planner): the observed
//     segment speeds (INRIX-like, with latency and noise) -> SpeedProfile -> kernel
//     smoothing vbar on the design grid (control.grid_step_m); density on the grid
//     (buffer.density_source: model cell averages or Greenshields FD of the observed
//     speeds); x_bn (buffer.locate: the dynamic zone's upstream end - or downstream end
//     with buffer.zone_anchor = "end" - or the standing bottleneck of the frontier tracker); DesignTargetSpeed -> target u on the grid ->
//     linearly interpolated to the cell centres -> RoadData::target_speed (AVs drive at
//     V = min(max_speed, u)); no standing bottleneck / no queue: u = vbar;
//  3. the solver advances the interval in substeps (control.substep_s): on each substep
//     the inflow is the exact mean of the episode's demand over the substep, and AVs are
//     inserted at the upstream end (see below); AVs that left are dropped afterwards;
//  4. measurement: segment speeds of the model state (observation.segment_speed), plus
//     Gaussian noise, pushed into a per-env history; the observation uses the snapshot
//     observation.latency_s old (with observation.predictor: the TSE predictor's forecast
//     of the segment speeds latency_s ahead of the last history_steps delayed snapshots,
//     src/tse/predictor.h, the paper's "Prediction Module" undoing the data latency; the
//     forecast also feeds the design and the frontier tracker in place of the delayed
//     snapshot); obs = vbar of it at anchor + observation.offsets_m, the
//     anchor being the dynamic zone's upstream end (so the obs is defined with or without
//     a detected bottleneck). Units: m/s.
//  5. reward = vehicles through the probe at the zone's downstream end during the
//     interval, in veh/h, times reward.scale.
//
// AV insertion: A += penetration * (admitted inflow of the substep); each time A passes an
// integer an AV enters, placed at the distance the entering traffic covered since the
// interpolated crossing time (so two AVs of one substep are not stacked). A starts at a
// random phase U[0, 1) per episode; initial AVs: round(rho_0 L penetration), evenly spread.
// Control off (SetControlEnabled(false)): no target profile at all (RoadData::target_speed
// empty, AV max speed +inf): AVs drive with the traffic; actions are ignored and
// info.rho_b is NaN. The design is still evaluated for info.bottleneck_found.
//
// Bottleneck tracking keeps the frontiers of the last buffer.persistence_updates updates
// (one per interval, stamped with the update time) and classifies them with
// design::ClassifyFrontiers, the stateless twin of BottleneckTracker (same report), so
// the tracker history is part of SaveState.
//
// Determinism: each env has its own RNGs (episode draws and measurement noise, std::
// mt19937_64 seeded from seed + i) and is stepped by one task; results are bit-identical
// for any thread count. The roads are stepped with model::AdvanceTo per env inside the
// env's parallel loop (the same per-road code RoadBatch runs), fused with the per-env
// design and observation work, because a RoadBatch's models are immutable and the zone
// law is re-drawn every episode.
#ifndef VSL_ENVS_TRAFFIC_ENV_H_
#define VSL_ENVS_TRAFFIC_ENV_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "envs/env_config.h"
#include "envs/vec_env_base.h"
#include "src/design/buffer_design.h"
#include "src/design/profile.h"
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
  // Validates cfg (EnvConfigError).
  TrafficVecEnv(EnvConfig cfg, int num_envs, int threads);

  std::string SaveState() const override;
  void LoadState(const std::string& bytes) override;

  // false: AVs drive with traffic (no target speeds); see above. Default true.
  void SetControlEnabled(bool on) { control_enabled_ = on; }
  // Where the AVs' target comes from: the buffer design of the action (kDesign, default)
  // or the optimal planner on the smoothed profile (kMpc, cfg.mpc; actions are ignored,
  // gap setting 0). One MpcPlanner per env; a solver failure falls back to the smoothed
  // profile (MpcPlanner::Plan) and is counted in mpc_fallbacks().
  enum class TargetPlanner { kDesign, kMpc };
  void SetTargetPlanner(TargetPlanner p) { target_planner_ = p; }
  int64_t mpc_solves() const { return mpc_solves_; }
  int64_t mpc_fallbacks() const { return mpc_fallbacks_; }
  bool control_enabled() const { return control_enabled_; }

  const EnvConfig& config() const { return cfg_; }
  const model::RoadModel& road_model(int i) const { return envs_[i].model; }
  const model::RoadData& road_data(int i) const { return envs_[i].data; }
  const EpisodeDraw& episode_draw(int i) const { return envs_[i].draw; }
  // Design applied during the last interval (or evaluated at reset).
  const design::DesignSummary& last_design(int i) const { return envs_[i].design; }
  // The newest measured segment speeds (before latency) and the observed ones (the delayed
  // snapshot, or the predictor's forecast of it when observation.predictor is set).
  const std::vector<double>& segment_centres_m() const { return seg_x_; }
  const std::vector<double>& measured_segment_speeds(int i) const;
  const std::vector<double>& observed_segment_speeds(int i) const;
  const std::vector<double>& design_grid_m() const { return grid_x_; }
  // Geometry used by reward / observation.
  double zone_start_m() const { return zone_start_m_; }
  double zone_end_m() const { return zone_end_m_; }
  int bottleneck_probe() const { return probe_bn_; }  // index into RoadData::cum_probe_veh
  int zone_inflow_probe() const { return probe_in_; }  // probe at the zone's upstream end
  // Episode demand (veh/s) of env i at episode time t (level and shift applied).
  double DemandRate(int i, double t) const;

 protected:
  void ResetEnv(int i, bool reseed, uint64_t seed, float* obs) override;
  void StepEnv(int i, double action, float* obs, float* reward, bool* terminated,
               EnvInfo* info) override;

 private:
  // Overlap weights of a set of bins [a_k, b_k) over the cells (CSR).
  struct Bins {
    std::vector<int> start;     // size nbins + 1, into cell / weight
    std::vector<int> cell;
    std::vector<double> weight;  // overlap length / bin length
  };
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
    std::vector<design::FrontierSnapshot> frontiers;  // last K updates, oldest first
    // Derived from the state above (recomputed by LoadState), used by the next design.
    design::SpeedProfile observed;
    std::optional<double> standing_bn;
    design::DesignSummary design;
    std::unique_ptr<planner::MpcPlanner> mpc;  // kMpc only, created on first use
    // Scratch.
    std::vector<double> seg, grid_vbar, grid_rho, grid_target, obs_vbar;
    std::vector<double> predicted;             // TSE forecast (observation.predictor)
    std::vector<const double*> predict_rows;   // its input rows, oldest first
    std::vector<int> grid_headway;
    std::vector<design::Frontier> found;
  };

  static Bins MakeBins(const std::vector<double>& edges, double dx, int cells);
  model::RoadSpec EpisodeSpec(double severity) const;
  void Measure(Env& e);                  // measured snapshot -> history, tracker
  void Refresh(Env& e);                  // observed profile + standing bottleneck
  void WriteObs(Env& e, float* obs);
  void Design(Env& e, double rho_b);     // fills e.design / e.grid_target
  void InsertAvs(Env& e, double admitted, double substep_s, double target0);
  double Uniform(std::mt19937_64& g, double a, double b) const;
  double Gaussian(std::mt19937_64& g) const;
  int LatencySlot(const Env& e) const;
  // The segment speeds the env acts on: the delayed snapshot or its forecast.
  const std::vector<double>& ObservedSegments(const Env& e) const;
  void Predict(Env& e) const;  // e.predicted from the delayed history (predictor only)

  EnvConfig cfg_;
  design::DesignOptions design_opts_;
  design::GreenshieldsFd fd_;
  bool control_enabled_ = true;
  TargetPlanner target_planner_ = TargetPlanner::kDesign;
  std::atomic<int64_t> mpc_solves_{0}, mpc_fallbacks_{0};
  int latency_steps_ = 0;
  const tse::SpeedPredictor* predictor_ = nullptr;  // cfg_.observation.predictor_impl
  int history_len_ = 1;  // delayed snapshots the observation reads (predictor: its window)
  int substeps_ = 1;
  double zone_start_m_ = 0.0, zone_end_m_ = 0.0;
  int probe_bn_ = 0, probe_in_ = 0;
  model::RoadSpec base_spec_;  // cfg_.road plus the env's probes
  std::vector<double> seg_x_;
  Bins seg_bins_;
  std::vector<double> grid_x_;
  Bins grid_bins_;
  std::vector<int> cell_grid_k_;        // cell -> grid piece k (target interpolation)
  std::vector<double> cell_grid_w_;     // weight of grid point k + 1
  std::vector<double> obs_x_;           // anchor + offsets
  std::vector<Env> envs_;
};

}  // namespace vsl::envs

#endif  // VSL_ENVS_TRAFFIC_ENV_H_
