// The target-speed pipeline of the control layer (paper, Figure "Data pipeline for the
// Speed Planner", steps 2-6; sections "TSE Enhancement" and "Target Design"). The one
// implementation the RL environment (training), `vsl plan` (deployment) and the
// microsimulation loop call: nothing else plans.
//
// One update on the latest TSE snapshot and the pings of the last fusion window:
//   Observe (steps 2-5a)
//   2. fusion: pings of the window overwrite sub-segments per lane (fusion.h);
//   3. kernel smoothing of each lane's fused profile on the planner grid
//      (design::SmoothSpeed, eq. desire_kernel / desire);
//   4. density on the grid: rho~ = fd.Density(fused speed) (design::GreenshieldsFd; with
//      planner.density_channel, the density the AVs' gaps imply where they drove, fusion.h),
//      or a
//      density the caller supplies (the env's oracle option, observation.density_source =
//      "model": the simulator's own cells; no deployment has it);
//   5a. sites: where a buffer is designed (control_options.h LocateOptions): every known
//      bottleneck head bottleneck.known_m, and, with bottleneck.identify, every standing
//      bottleneck the frontier tracker finds (one design::BottleneckTracker per lane, with
//      history; on the snapshot's segment profile, or with bottleneck.identify_on = "fused"
//      on the unsmoothed fused profile, see control_options.h for why) that is not within
//      known_match_m of a known one; per site the observation: the smoothed fused profile
//      at x_bn + obs_positions_m (clamped to the corridor, DESIGN.md section 7).
//   Design (steps 5b-6), given one rho_b per (lane, site) in Plan order:
//   5b. design::DesignTargetSpeed at every site (buffer + deceleration + gap rule; the same
//      design code everywhere); a lane's target is the pointwise minimum of its sites'
//      targets (each is vbar outside its own buffer and ramp, and the minimum keeps each
//      ramp's deceleration bound) and its max_headway the pointwise maximum; a lane with no
//      site gets vbar and gap_elsewhere. TargetMode::kMpc replaces 5b: no rho_b, each lane's
//      target is the optimal planner's (mpc_planner.h) on the same smoothed profile, for a
//      virtual vehicle entering at start_m at plan time; max_headway = gap_elsewhere; a
//      lane whose smoothed profile equals an earlier lane's reuses its plan.
//      Gradual switch-on (buffer.switch_on_s > 0): while a lane's buffer has been on for
//      t < switch_on_s (since the first update that designed one), its sites are designed
//      with the floor of u_b raised to gamma - (t / switch_on_s) (gamma - min_target), so
//      the AVs' target falls from vbar to u_b over switch_on_s instead of at once.
//      Guard (issue 26, [guard] enabled, control_options.h GuardOptions): a site whose
//      calibrated bound (design::SiteGainBound, `vsl analyze`'s) is not positive is designed
//      with rho_b = 0 ("off") and reported as guard_closed (Site::guard_open false); the
//      policy is still queried there (its rho_b is reported), so the env's rows and the
//      planner's stay the same. An action "off" (RhoBOfAction, buffer_policy.h) reaches the
//      design as rho_b = 0 too.
//   6. the Plan (target and max_headway per lane and grid point, every stage for the
//      --out-profile), which src/planner/plan_output.h writes as speed_planner.json.
//   Update = Observe, one batched BufferPolicy query over all (lane, site) rows, Design.
//   Zone inputs (planner.zone_inputs, zone_estimate.h): Observe also adds each lane's new
//   pings inside the zone (time after the previous update's now; at the first update, or
//   after a gap longer than planner.max_snapshot_age_s, the window's, and the running sums
//   start again, with Plan::zone_note saying so) to the lane's running least-squares sums,
//   and sets LanePlan::zone_*; a policy that observes them gets them at the end of each row.
//
// The env calls Observe at the end of a step (its agent sees the primary site's
// observation) and Design with the agent's action at the start of the next: the same
// calls the deployed planner makes within one Update, so the same snapshot, pings and
// rho_b give bit-identical targets, headways and rho_b (tests/envs/parity_test.cc).
//
// Observe is transactional: if it throws (bad snapshot, stale data), the tracker history is
// left as it was before the call.
#ifndef VSL_SRC_CONTROL_PIPELINE_H_
#define VSL_SRC_CONTROL_PIPELINE_H_

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "src/control/buffer_policy.h"
#include "src/control/control_options.h"
#include "src/control/fusion.h"
#include "src/control/mpc_planner.h"
#include "src/control/tse.h"
#include "src/control/zone_estimate.h"
#include "src/design/bottleneck_identification.h"
#include "src/design/buffer_design.h"
#include "src/design/profile.h"

namespace vsl::control {

// How the target is made from the smoothed profile (controller.h maps the registry's names).
enum class TargetMode { kDesign, kMpc };
const char* TargetModeName(TargetMode m);  // "design", "mpc"

// A place where a buffer is designed in one lane.
struct Site {
  double x_m = 0.0;                      // bottleneck head x_bn
  bool known = false;                    // from bottleneck.known_m (else identified)
  std::vector<double> obs_mps;           // smoothed speed at x_m + obs_positions_m
  std::vector<double> obs_density;       // the lane's density there (ObserveDensityAt)
  std::size_t obs_outside_corridor = 0;  // obs points clamped to the corridor edge
  double rho_b_veh_per_m = 0.0;          // the rho_b designed with (after Design)
  design::DesignSummary design;          // its design (after Design)
  bool guard_open = true;                // the guard lets a buffer be laid (always without it)
};

// Every stage of one lane on the planner grid (the --out-profile content).
struct LanePlan {
  int lane_num = 0;
  std::vector<double> raw_mps;            // segment profile (interpolated)
  std::vector<double> fused_mps;          // after fusion (== raw without pings)
  std::vector<double> smoothed_mps;       // kernel smoothing of the fused profile
  std::vector<double> density_veh_per_m;  // density estimate rho~ (or the oracle's)
  std::vector<double> target_mps;         // target speed (<= smoothed in kDesign)
  std::vector<int> max_headway;           // ACC gap setting 0/1/2
  design::BottleneckReport bottleneck;    // frontiers of this update, classified
  std::vector<Site> sites;                // upstream to downstream
  // The primary site is the most downstream one (sites.back()); these mirror it.
  design::DesignSummary design;  // kNoBottleneck without sites
  bool policy_queried = false;   // true when the lane has a site (kDesign)
  bool guard_open = true;        // the primary site's guard decision (true without a site)
  double rho_b_veh_per_m = 0.0;
  std::vector<double> obs_mps;
  std::size_t obs_outside_corridor = 0;
  std::optional<MpcReport> mpc;   // kMpc: solve status (or the fallback's why)
  int mpc_reused_from_lane = -1;  // kMpc: lane_num whose identical plan was reused
  std::size_t fusion_vehicles = 0;
  std::size_t fusion_cells = 0;
  // Zone inputs (planner.zone_inputs; zone_estimate.h): the day's severity and capacity
  // estimates from the running sums, the zone's fresh density, the pings this update added.
  double zone_severity = 1.0;
  double zone_capacity_veh_per_s = 0.0;
  double zone_density_veh_per_m = 0.0;
  std::size_t zone_pings = 0;
};

struct Plan {
  double published_at = 0.0;  // the `now` of the update (Unix s in the field)
  double tse_time_s = 0.0;    // time of the snapshot planned on
  std::vector<double> grid_x;
  std::vector<LanePlan> lanes;  // order of ControlOptions::lane_nums
  FusionStats fusion;
  TargetMode mode = TargetMode::kDesign;
  std::size_t policy_queries = 0;  // batched forward calls in this update (0 or 1)
  std::size_t mpc_solves = 0;      // QPs solved in this update (lanes minus reused ones)
  // The guard's bound of the sites (every site shares it); nullopt without the guard.
  std::optional<design::SiteBound> guard;
  double mpc_solve_ms = 0.0;  // their total wall time
  // A stateful policy's warning of this update (BufferPolicy::BeginUpdate: its memory was
  // reinitialised after a gap); empty otherwise.
  std::string policy_note;
  // The zone inputs' warning of this update (their running sums started again); else empty.
  std::string zone_note;
  // (lane, site) rows of the policy query, in lane then site order.
  std::size_t sites() const;
};

class ControlPipeline {
 public:
  // Validates opts (vsl::KeyError). obs_positions_m: the policy's observation offsets (the
  // env's observation.offsets_m), strictly increasing.
  ControlPipeline(ControlOptions opts, TargetMode mode, std::vector<double> obs_positions_m);
  ~ControlPipeline();
  ControlPipeline(ControlPipeline&&) noexcept;
  ControlPipeline& operator=(ControlPipeline&&) noexcept;

  // Feeds an earlier snapshot to the bottleneck history only (no fusion, no plan). Same
  // snapshot checks as Observe, except staleness.
  void AddHistory(const TseSnapshot& snapshot);
  // Steps 2-5a on the latest snapshot. The snapshot must be valid (positions finite and
  // strictly increasing, speeds finite in [0, max_speed_mps], >= 1 knot inside the
  // corridor; knots outside are ignored), strictly later than the previous update, and
  // fresh (tse.h CheckFresh). vsl::InputError otherwise, with the history untouched.
  // density: nullptr (the FD estimate), or grid().size() densities used in every lane.
  void Observe(const TseSnapshot& latest, const std::vector<Ping>& pings, double now, Plan* out,
               const std::vector<double>* density = nullptr);
  // Steps 5b-6 on a Plan that Observe filled: rho_b has out->sites() entries (finite, > 0;
  // ignored with kMpc).
  void Design(const double* rho_b, std::size_t n, Plan* out);
  // The deployed planner: Observe, the policy query over all sites (one batched call; none
  // when no lane has a site), Design. policy may be null with kMpc.
  void Update(const TseSnapshot& latest, const std::vector<Ping>& pings, double now,
              BufferPolicy* policy, Plan* out);
  Plan Update(const TseSnapshot& latest, const std::vector<Ping>& pings, double now,
              BufferPolicy* policy);

  // The policy observation rows of *plan's sites (lane then site order), float32 as the
  // policy takes them: the speeds, and with with_density then the densities (a policy that
  // observes the density channel, BufferPolicy::observes_density), and with with_zone then
  // the lane's zone inputs (q_cap_hat, rho_zone; BufferPolicy::observes_zone).
  void SiteObservations(const Plan& plan, std::vector<float>* obs, bool with_density = false,
                        bool with_zone = false) const;
  // The lane's density estimate (LanePlan::density_veh_per_m, linear on the grid) at
  // x_bn + obs_positions_m, clamped to the corridor (obs_positions().size() values).
  void ObserveDensityAt(const LanePlan& lane, double x_bn, double* rho) const;
  // The same at one position x (not clamped), linear on the grid.
  double DensityOnGrid(const LanePlan& lane, double x) const;
  // The observation at an arbitrary head x_bn in lane li of the last Observe (the env's
  // observation when no site exists; obs_positions().size() values).
  void ObserveAt(std::size_t li, double x_bn, double* obs) const;

  // Tracker state, for exact save/restore of the env.
  struct State {
    std::vector<std::vector<design::FrontierSnapshot>> history;  // per lane
    std::vector<std::size_t> tracker_updates;
    std::optional<double> last_time_s;
    std::size_t updates = 0;
    std::vector<std::optional<double>> buffer_on_since_s;  // per lane (buffer.switch_on_s)
    // Zone inputs: per lane running sums, and the now of the update that last added to them.
    std::vector<ZoneSums> zone_sums;
    std::optional<double> zone_last_now_s;
  };
  State state() const;
  // The same into *s, reusing its storage (the env saves it every step).
  void SaveState(State* s) const;
  void Restore(const State& s);
  void Reset();

  const ControlOptions& options() const { return opts_; }
  TargetMode mode() const { return mode_; }
  const std::vector<double>& grid() const { return grid_; }
  const std::vector<double>& obs_positions() const { return obs_positions_; }
  std::size_t updates() const { return updates_; }
  // The guard's bound (nullopt when [guard] is off), computed once at construction.
  const std::optional<design::SiteBound>& guard() const { return guard_; }
  std::optional<double> last_time_s() const { return last_time_; }

 private:
  // Knots of the snapshot inside the corridor into seg_x_/seg_v_, after the checks.
  void LoadSnapshot(const TseSnapshot& s);
  void Sites(LanePlan* lane, std::size_t li);
  void PlanMpc(Plan* out);
  // The zone inputs of lane li (header) into *L and zone_next_[li].
  void ZoneInputs(const std::vector<Ping>& pings, double now, bool restart, std::size_t li,
                  LanePlan* L);

  ControlOptions opts_;
  TargetMode mode_ = TargetMode::kDesign;
  std::vector<double> obs_positions_;
  std::unique_ptr<MpcPlanner> mpc_;  // kMpc only
  std::optional<design::SiteBound> guard_;
  std::vector<double> grid_;
  std::vector<design::BottleneckTracker> trackers_;  // one per lane
  std::vector<design::BottleneckTracker> backup_;    // trackers_ before Observe (scratch)
  std::optional<double> last_time_;
  std::size_t updates_ = 0;
  // Per lane: the `now` of the first update of the lane's current buffer (any site with a
  // buffer), nullopt while it has none (gradual switch-on, buffer.switch_on_s).
  std::vector<std::optional<double>> on_since_;
  design::DesignOptions gradual_;  // opts_.design with the switch-on floor (scratch)
  // Scratch reused between updates.
  std::vector<double> seg_x_, seg_v_;
  std::vector<double> id_x_, id_v_;  // identification samples (empty: the fused knots)
  design::SpeedProfile segment_;
  std::vector<FusedLane> fused_;
  FusionScratch fusion_scratch_;
  std::vector<design::SpeedProfile> lane_profiles_;
  std::vector<double> site_target_;
  std::vector<int> site_headway_;
  std::vector<float> obs_rows_;
  std::vector<double> rho_rows_;
  std::vector<std::size_t> row_lane_;  // lane of each policy row (BeginUpdate)
  // Zone inputs (opts_.zone_inputs.enabled only).
  ZoneEstimator zone_;
  std::vector<ZoneSums> zone_sums_, zone_next_;  // per lane: committed, this Observe's
  std::optional<double> zone_last_now_;
};

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_PIPELINE_H_
