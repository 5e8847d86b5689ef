// The runtime speed planner (paper, Figure "Data pipeline for the Speed Planner", steps
// 2-6; sections "TSE Enhancement" and "Target Design"). One Update() per TSE snapshot:
//
//   2. fusion: pings of the last interval overwrite sub-segments per lane (fusion.h);
//   3. kernel smoothing of each lane's fused profile on the planner grid
//      (design::SmoothSpeed, eq. desire_kernel / desire);
//   4. bottleneck identification on the unsmoothed fused profile, with history
//      (one design::BottleneckTracker per lane: standing vs shockwave);
//   5. only where a standing bottleneck x_bn is identified: the FD density estimate
//      rho~ = fd.Density(fused speed) on the grid (design::GreenshieldsFd), the policy's
//      rho_b from the smoothed speed at x_bn + obs_positions_m (clamped to the corridor),
//      and design::DesignTargetSpeed (buffer + deceleration + gap rule) — the same design
//      code as the RL environment. Otherwise the target is the smoothed profile and the
//      gap is the design's gap_elsewhere.
//   6. the Plan, which plan_output.h writes as speed_planner.json.
//
// Lanes with a standing bottleneck are batched into one policy forward call.
//
// PlannerKind::kMpc (vsl plan --planner mpc) replaces step 5: no policy and no buffer
// design; each lane's target is the optimal planner's (mpc_planner.h) on the same smoothed
// profile (steps 2-4 run as above, the bottleneck report included), for a virtual vehicle
// entering the corridor's upstream end start_m at plan time `now`: the target at x is the
// planned speed v^p when the planned trajectory s^p reaches x. Where the solver fails, the
// lane falls back to the smoothed profile (LanePlan::mpc says why). max_headway is the
// design's gap_elsewhere everywhere. A lane whose smoothed profile is identical to an
// earlier lane's (the common case: INRIX segments are per road, not per lane, and only
// pings make lanes differ) reuses that lane's plan instead of solving the same QP again.
// Update() is transactional: if it throws (bad snapshot, stale data, a policy output out
// of bounds), the tracker history is left as it was before the call.
#ifndef VSL_SRC_PLANNER_SPEED_PLANNER_H_
#define VSL_SRC_PLANNER_SPEED_PLANNER_H_

#include <cstddef>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "src/design/bottleneck_identification.h"
#include "src/design/buffer_design.h"
#include "src/design/profile.h"
#include "src/planner/fusion.h"
#include "src/planner/mpc_planner.h"
#include "src/planner/planner_options.h"
#include "src/planner/policy.h"
#include "src/planner/tse_io.h"

namespace vsl::planner {

// Which planner turns the smoothed profile into the target (vsl plan --planner).
enum class PlannerKind { kRl, kMpc };
const char* PlannerKindName(PlannerKind k);  // "rl", "mpc"
// "rl" or "mpc"; vsl::InputError naming `what` (e.g. "--planner") otherwise.
PlannerKind ParsePlannerKind(const std::string& name, const std::string& what);

// Every stage of one lane on the planner grid (the --out-profile content).
struct LanePlan {
  int lane_num = 0;
  std::vector<double> raw_mps;            // segment profile (interpolated)
  std::vector<double> fused_mps;          // after fusion (== raw without pings)
  std::vector<double> smoothed_mps;       // kernel smoothing of the fused profile
  std::vector<double> density_veh_per_m;  // FD estimate rho~ of the fused speed
  std::vector<double> target_mps;         // designed target speed (<= smoothed with kRl)
  std::vector<int> max_headway;           // ACC gap setting 0/1/2
  design::BottleneckReport bottleneck;    // frontiers of this update, classified
  design::DesignSummary design;           // buffer / deceleration extents (kRl only)
  std::optional<MpcReport> mpc;           // kMpc only: solve status (or the fallback's why)
  int mpc_reused_from_lane = -1;          // kMpc: lane_num whose identical plan was reused
  bool policy_queried = false;
  double rho_b_veh_per_m = 0.0;           // valid when policy_queried
  std::vector<double> obs_mps;            // the observation given to the policy
  std::size_t obs_outside_corridor = 0;   // obs points clamped to the corridor edge
  std::size_t fusion_vehicles = 0;
  std::size_t fusion_cells = 0;
};

struct Plan {
  double published_at = 0.0;  // Unix s, the `now` of Update
  double tse_time_s = 0.0;    // time of the snapshot planned on
  std::vector<double> grid_x;
  std::vector<LanePlan> lanes;  // order of PlannerOptions::lane_nums
  FusionStats fusion;
  std::size_t policy_queries = 0;  // forward calls in this update (0 or 1)
  PlannerKind planner = PlannerKind::kRl;
  std::size_t mpc_solves = 0;  // QPs solved in this update (lanes minus reused ones)
  double mpc_solve_ms = 0.0;   // their total wall time
};

class SpeedPlanner {
 public:
  // Validates opts and the policy's compatibility with the corridor (vsl::InputError).
  // policy must not be null.
  SpeedPlanner(PlannerOptions opts, std::shared_ptr<BufferPolicy> policy);
  // kRl: as above. kMpc: policy is not used and may be null; opts.mpc configures the
  // optimal planner.
  SpeedPlanner(PlannerOptions opts, PlannerKind kind, std::shared_ptr<BufferPolicy> policy);

  // Feeds an earlier snapshot to the bottleneck history only (no fusion, no plan).
  // Same snapshot checks as Update, except staleness.
  void AddHistory(const TseSnapshot& snapshot);
  // Plans on the latest snapshot. The snapshot must be valid (positions finite and
  // strictly increasing, speeds finite in [0, max_speed_mps], >= 1 knot inside the
  // corridor; knots outside are ignored), strictly later than the previous update, and
  // fresh (tse_io.h CheckFresh). vsl::InputError otherwise, with the history untouched.
  Plan Update(const TseSnapshot& latest, const std::vector<Ping>& pings, double now);
  void Update(const TseSnapshot& latest, const std::vector<Ping>& pings, double now,
              Plan* out);

  const PlannerOptions& options() const { return opts_; }
  const std::vector<double>& grid() const { return grid_; }
  std::size_t updates() const { return updates_; }
  std::optional<double> last_time_s() const { return last_time_; }
  PlannerKind kind() const { return kind_; }
  bool has_policy() const { return policy_ != nullptr; }
  BufferPolicy& policy() {
    if (!policy_) throw std::logic_error("planner: no policy (--planner mpc)");
    return *policy_;
  }
  void Reset();

 private:
  // Knots of the snapshot inside the corridor into seg_x_/seg_v_, after the checks.
  void LoadSnapshot(const TseSnapshot& s);
  // kMpc step 5 for every lane of *out (steps 2-4 done): target, max_headway, report.
  void PlanMpc(Plan* out);

  PlannerOptions opts_;
  PlannerKind kind_ = PlannerKind::kRl;
  std::shared_ptr<BufferPolicy> policy_;
  std::unique_ptr<MpcPlanner> mpc_;  // kMpc only
  std::vector<double> grid_;
  std::vector<design::BottleneckTracker> trackers_;  // one per lane
  std::optional<double> last_time_;
  std::size_t updates_ = 0;
  // Scratch reused between updates.
  std::vector<double> seg_x_, seg_v_;
  design::SpeedProfile segment_;
  std::vector<FusedLane> fused_;
  std::vector<design::SpeedProfile> lane_profiles_;
  std::vector<float> obs_;
};

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_SPEED_PLANNER_H_
