#include "src/planner/plan_log.h"

#include "src/design/buffer_design.h"
#include "src/util/input_error.h"
#include "src/util/str_printf.h"

namespace vsl::planner {

using util::StrPrintf;

std::string PlannerLogLine(const control::BufferPolicy* policy,
                           const control::ControlOptions& opts) {
  if (policy) return StrPrintf("vsl plan: policy %s\n", policy->Describe().c_str());
  const control::MpcOptions& m = opts.mpc;
  return StrPrintf(
      "vsl plan: planner mpc (Ipopt QP): d_max %g m, speeds [%g, %g] m/s, horizon "
      "%g m, time step %g s\n",
      m.d_max_m, m.v_min_mps, m.v_max_mps, m.horizon_m, m.time_step_s);
}

std::string TseReadLog(const TseReadResult& tse, const control::ControlOptions& opts,
                       const std::string& tse_path) {
  if (tse.ignored_outside == 0) return "";
  return StrPrintf("vsl plan: %s: ignored %zu of %zu rows outside the corridor [%g, %g]\n",
                   tse_path.c_str(), tse.ignored_outside, tse.rows, opts.start_m, opts.end_m);
}

std::string OneShotLog(const OneShotResult& shot, const std::string& pings_path,
                       const std::string& out_path) {
  std::string s;
  const TseReadResult& tse = shot.tse;
  const control::Plan& plan = shot.plan;
  const auto& f = plan.fusion;
  if (!pings_path.empty())
    s += StrPrintf(
        "vsl plan: pings: %zu used (%zu vehicles), ignored %zu outside the window, "
        "%zu outside the corridor, %zu on unknown lanes\n",
        f.pings_used, f.vehicles, f.pings_outside_window, f.pings_outside_corridor,
        f.pings_unknown_lane);
  for (const auto& l : plan.lanes) {
    if (l.mpc) {
      if (l.mpc_reused_from_lane >= 0)
        s += StrPrintf("vsl plan: lane %d: mpc plan of lane %d (same smoothed profile)\n",
                       l.lane_num, l.mpc_reused_from_lane);
      else
        s += StrPrintf("vsl plan: lane %d: mpc %s (%.3f ms)\n", l.lane_num, l.mpc->message.c_str(),
                       l.mpc->solve_ms);
      continue;
    }
    for (const control::Site& site : l.sites) {
      // The guard's decision (issue 26), only where it is on: the log reads as before.
      std::string guard;
      if (plan.guard)
        guard = std::string(", guard_open=") + (site.guard_open ? "1" : "0") + " (rate bound " +
                FormatValue(plan.guard->rate_gain_veh_per_s) + " veh/s" +
                (plan.guard->platoon_locks ? ", platoon lock" : "") + ")";
      s += StrPrintf(
          "vsl plan: lane %d: %s bottleneck at %.1f m, rho_b %.4g veh/m, "
          "%s, buffer [%.1f, %.1f] m, deceleration from %.1f m%s\n",
          l.lane_num, site.known ? "known" : "standing", site.x_m, site.rho_b_veh_per_m,
          design::DesignStatusName(site.design.status), site.design.buffer_start_m,
          site.design.x_bn_m, site.design.decel_start_m, guard.c_str());
    }
  }
  s += StrPrintf(
      "vsl plan: wrote %s (%zu snapshots, %zu lanes x %zu points) policy_queries=%zu "
      "latency_ms=%.3f\n",
      out_path.c_str(), tse.snapshots.size(), plan.lanes.size(), plan.grid_x.size(),
      plan.policy_queries, shot.latency_ms);
  return s;
}

}  // namespace vsl::planner
