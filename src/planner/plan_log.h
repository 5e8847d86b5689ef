// `vsl plan`'s log lines on stderr (tools/plan_cmd.cc): which planner runs, and what a
// one-shot plan did: rows outside the corridor, the pings used, each lane's MPC solve or
// sites (bottleneck, rho_b, design status, buffer, the guard's decision where it is on), and
// the files written with the policy queries and the latency.
#ifndef VSL_SRC_PLANNER_PLAN_LOG_H_
#define VSL_SRC_PLANNER_PLAN_LOG_H_

#include <string>

#include "src/control/buffer_policy.h"
#include "src/control/control_options.h"
#include "src/planner/one_shot.h"

namespace vsl::planner {

// "vsl plan: policy <Describe()>" with a policy, else the MPC's bounds and grid.
std::string PlannerLogLine(const control::BufferPolicy* policy,
                           const control::ControlOptions& opts);

// The TSE file's rows outside the corridor, when there were any ("" otherwise).
std::string TseReadLog(const TseReadResult& tse, const control::ControlOptions& opts,
                       const std::string& tse_path);

// The lines after a one-shot plan was written (pings_path empty: no pings line).
std::string OneShotLog(const OneShotResult& shot, const std::string& pings_path,
                       const std::string& out_path);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_PLAN_LOG_H_
