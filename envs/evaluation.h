// Headless evaluation of controllers on the traffic environment (used by `vsl evaluate`
// and by the baseline-gain measurement). Episodes run as parallel envs of one
// TrafficVecEnv (env k is episode k, seeded seed + k), each for max_episode_steps
// intervals with autoreset off, so the whole episode, its last state included, is seen.
//
// Controllers: the control layer's registry (src/control/controller.h):
//   "none"            control off: AVs drive with traffic, no target speeds
//                     (TrafficVecEnv::SetControlEnabled(false));
//   "constant:<rho>"  rho_b = <rho> veh/m every interval (the caller refuses values outside
//                     the action bounds, control::CheckConstantInBounds);
//   "sweep"           constants on a grid of `sweep_points` values over the action bounds
//                     (rho_min + k (rho_max - rho_min) / (points - 1));
//   "mpc"             the optimal planner (src/control/mpc_planner.h, config [mpc]) on the
//                     smoothed profile sets the AVs' targets every interval
//                     (TrafficVecEnv::SetTargetMode(kMpc)); run on one thread, since
//                     concurrent Ipopt/MUMPS solves are untested;
//   "policy"          a learned policy: a Controller callback (RunEpisodes).
//
// Summary metrics per controller (means over episodes):
//   throughput_veh_per_h  mean over the episode's intervals of the bottleneck discharge;
//   mean_speed_mps        episode VKT / VHT (space-mean speed over road and time);
//   speed_std_mps         mean over intervals of the std of cell speeds over the road;
//   travel_time_h         total vehicle-hours on the road during the episode (VHT; add
//                         queue_veh_h for the delay of vehicles waiting upstream).
#ifndef VSL_ENVS_EVALUATION_H_
#define VSL_ENVS_EVALUATION_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "envs/env_config.h"
#include "envs/traffic_env.h"
#include "src/control/buffer_policy.h"
#include "src/control/controller.h"

namespace vsl::envs {

using Controller = std::function<void(const std::vector<float>& obs, int num_envs, int obs_dim,
                                      std::vector<float>* rho_b)>;

// A learned policy as a Controller (rho_b = policy.Query(obs), batched over the envs).
// The policy must outlive the Controller.
Controller PolicyController(control::BufferPolicy* policy);
// vsl::InputError "<policy_name>: policy observation offsets (N points) do not match
// observation.offsets_m of <config_name>" unless the policy observes at cfg's offsets.
void CheckObservationOffsets(const std::vector<double>& policy_offsets_m, const EnvConfig& cfg,
                             const std::string& policy_name, const std::string& config_name);

// vsl::InputError "<policy_name>: policy observation memory (...) does not match
// observation.memory_snapshots / memory_actions of <config_name>" unless they agree, and
// the same for the density channel (observes_density vs observation.density_channel).
void CheckObservationLayout(const control::BufferPolicy& policy, const EnvConfig& cfg,
                            const std::string& policy_name, const std::string& config_name);

// kSweep -> the constants of the sweep over the action bounds; any other kind -> itself.
std::vector<control::ControllerSpec> ExpandController(const control::ControllerSpec& spec,
                                                      const EnvConfig& cfg, int sweep_points);

// Per-episode fields over time and space (frames = interval ends, frame 0 = the initial
// state), for HDF5 (DESIGN.md section 6 layout) and PNG output.
struct EpisodeFields {
  std::vector<double> x_m;           // cells, cell centres
  std::vector<double> t_s;           // frames
  std::vector<double> density;       // frames x cells, veh/m
  std::vector<double> speed;         // frames x cells, m/s
  std::vector<double> target_speed;  // frames x cells, m/s; NaN: no target (control
                                     // off or frame 0); frame k: applied in (t_{k-1}, t_k]
  std::vector<int64_t> av_ids;       // AVs seen in the episode (columns)
  std::vector<double> av_position;   // frames x avs, m, NaN when not on the road
  std::vector<double> av_speed;      // frames x avs, m/s, NaN when not on the road
  std::vector<double> cum_inflow, cum_outflow, queue;  // frames, veh
  std::vector<double> throughput_veh_per_h;            // frames (frame 0: 0)
  std::vector<double> rho_b;                           // frames (frame 0 / control off: NaN)
  // planner.zone_inputs only (else empty): the primary lane's running severity estimate
  // and its capacity q_cap_hat at each frame (src/control/zone_estimate.h).
  std::vector<double> zone_severity, zone_capacity;
  int frames() const { return static_cast<int>(t_s.size()); }
  int cells() const { return static_cast<int>(x_m.size()); }
};

struct EpisodeSummary {
  double throughput_veh_per_h = 0.0;
  double mean_speed_mps = 0.0;
  double speed_std_mps = 0.0;
  double travel_time_h = 0.0;
  double distance_km = 0.0;
  double queue_veh_h = 0.0;  // integral of the upstream point queue (veh h)
  double episode_return = 0.0;
  double discharged_veh = 0.0;  // vehicles through the bottleneck probe
  // The episode's random draws (demand level and shift, bottleneck severity, initial
  // density): what the controller could not see, kept so that a result can be read per day.
  EpisodeDraw draw;
};

struct EvalResult {
  std::string controller;
  double throughput_veh_per_h = 0.0;  // means over episodes (see the file comment)
  double mean_speed_mps = 0.0;
  double speed_std_mps = 0.0;
  double travel_time_h = 0.0;
  double queue_veh_h = 0.0;
  double episode_return = 0.0;
  std::vector<EpisodeSummary> episodes;
  std::vector<EpisodeFields> fields;  // when record_fields
};

// Runs `episodes` episodes (env k seeded seed + k). controller == nullptr: control off.
EvalResult RunEpisodes(const EnvConfig& cfg, const std::string& name, const Controller* controller,
                       int episodes, uint64_t seed, int threads, bool record_fields,
                       control::TargetMode target = control::TargetMode::kDesign);
// One registry spec other than "policy" (kSweep expands to several results).
std::vector<EvalResult> RunBaseline(const EnvConfig& cfg, const control::ControllerSpec& spec,
                                    int sweep_points, int episodes, uint64_t seed, int threads,
                                    bool record_fields);

// Writes the evaluation HDF5 atomically: one group per controller (/none, /constant_0.15,
// /policy; control::ControllerSpec::tag) with one subgroup per episode: the DESIGN.md
// section 6 datasets (io::WriteFieldRecord) plus /target_speed (frames, cells), /throughput
// and /rho_b (frames), /av/id, and the episode's summary attributes; /summary is a table
// (one row per controller, attribute "controllers" names them); each episode group also
// carries its draws (attributes demand_level, demand_shift_s, severity,
// initial_density_veh_per_m: EpisodeSummary::draw); root attributes
// (io::WriteRootAttributes) and "policy" (the policy's source, when not empty).
void WriteEvaluationH5(const std::string& path, const std::vector<EvalResult>& results,
                       const std::string& config_toml, const std::string& policy_source);

// "controller=<name> throughput_veh_per_h=<x> mean_speed_mps=<y> speed_std_mps=<z>
//  travel_time_h=<t>" (the line `vsl evaluate` prints).
std::string FormatEvalLine(const EvalResult& r);

// The gain of the best constant rho_b over no control (the reason to learn).
struct BaselineGain {
  EvalResult none;
  std::vector<EvalResult> sweep;
  int best = -1;                     // index into sweep (highest throughput)
  double throughput_gain_pct = 0.0;  // 100 (best / none - 1)
  double speed_std_change_pct = 0.0;
};
BaselineGain MeasureBaselineGain(const EnvConfig& cfg, int sweep_points, int episodes,
                                 uint64_t seed, int threads);

// The summary `vsl evaluate` prints under its table (issue 27 item 4, a fair baseline).
// The best constant of a sweep picked and scored on the same episodes is a best-of-N pick
// on those episodes ("in-sample": an upper bound on what any constant chosen beforehand
// reaches there). The fair one is picked on training seeds (a sweep on other episodes,
// the ones the trainer's envs use: seed train.seed + k) and scored on the held-out ones.
struct EvaluationSummary {
  const EvalResult* none = nullptr;
  const EvalResult* best_in_sample = nullptr;  // highest held-out throughput of the sweep
  const EvalResult* train_pick = nullptr;      // held-out result of the training-seed pick
  const EvalResult* off = nullptr;             // constant:off (issue 26), reported beside
  const EvalResult* policy = nullptr;
  // The training-seed sweep (empty: not run): its pick and its throughput there.
  std::string train_pick_name;
  double train_pick_train_throughput_veh_per_h = 0.0;
  uint64_t train_seed = 0;
  int train_episodes = 0;
};
// results: the held-out evaluation (none, the sweep, ..., policy); train_sweep: the sweep's
// constants on the training seeds (may be empty). The pointers point into results.
EvaluationSummary SummarizeEvaluation(const std::vector<EvalResult>& results,
                                      const std::vector<EvalResult>& train_sweep,
                                      uint64_t train_seed, int train_episodes);
// The "# ..." lines under the table (each without its newline).
std::vector<std::string> FormatSummaryLines(const EvaluationSummary& s);
// One CSV row per held-out controller: controller, the four metrics, and the throughput
// relative to none, to the in-sample best constant and to the training-seed pick (%; empty
// where that baseline was not run): throughput_vs_none_pct, pct_of_best_constant_in_sample,
// pct_of_constant_picked_on_training_seeds; then one row per training-seed constant
// (controller "train:constant:<rho_b>", only the throughput column and picked_on_training).
std::string FormatSummaryCsv(const std::vector<EvalResult>& results,
                             const std::vector<EvalResult>& train_sweep,
                             const EvaluationSummary& s);

}  // namespace vsl::envs

#endif  // VSL_ENVS_EVALUATION_H_
