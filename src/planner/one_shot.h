// The one-shot plan of `vsl plan --tse T.csv` (tools/plan_cmd.cc) and of the Python
// module's vsl.plan: the controller and its policy, then one plan on a TSE file. Both front
// ends call these, so they plan the same way and refuse the same input.
#ifndef VSL_SRC_PLANNER_ONE_SHOT_H_
#define VSL_SRC_PLANNER_ONE_SHOT_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "src/control/buffer_policy.h"
#include "src/control/control_options.h"
#include "src/control/controller.h"
#include "src/control/pipeline.h"
#include "src/planner/tse_io.h"
#include "src/tse/predictor.h"

namespace vsl::planner {

// What `vsl plan` plans with: --controller policy (the default; needs a policy),
// constant:<rho_b> or mpc. vsl::InputError for none, sweep, or a missing policy.
struct PlannerSetup {
  control::ControllerSpec controller;
  std::shared_ptr<control::BufferPolicy> policy;  // null with mpc
};
// Parses --controller (before any file is read, so its errors come first).
// have_policy: a policy is given; the policy controller refuses to plan without one.
control::ControllerSpec ParsePlanController(const std::string& controller, bool have_policy);
// policy: an already loaded policy (the Python module's vsl.Policy) or null, then
// policy_path is loaded (TorchPolicy, one thread) when the controller needs one.
// The policy is checked against the corridor (control::CheckPolicyCompatible).
PlannerSetup SetUpPlanner(const control::ControlOptions& opts,
                          const control::ControllerSpec& controller, const std::string& policy_path,
                          std::shared_ptr<control::BufferPolicy> policy = nullptr);
// The pipeline of that setup: its target mode, its policy's observation offsets.
control::ControlPipeline MakePlannerPipeline(const control::ControlOptions& opts,
                                             const PlannerSetup& setup);

// The memory of a policy with observation memory (control::MemoryPolicy, issue 27) across
// processes: `vsl plan --memory-state FILE` loads it before the update (when FILE exists)
// and writes it atomically after a successful one, so consecutive one-shot plans and a
// restarted service continue the same memory; BeginUpdate reinitialises it (the plan's
// policy_note says so) when the saved update is older than planner.max_snapshot_age_s.
// No-ops for a policy without memory or an empty path. Load: vsl::InputError naming the
// file when it is not a state of this policy.
void LoadPolicyMemory(control::BufferPolicy* policy, const std::string& path);
void SavePolicyMemory(const control::BufferPolicy* policy, const std::string& path);

struct OneShotRequest {
  std::string tse_path;
  std::string pings_path;     // empty: no pings
  std::optional<double> now;  // plan time, Unix s; default the wall clock
  // TSE predictor (tse export): the latest snapshot is replaced by its forecast.
  std::shared_ptr<tse::FramePredictor> predictor;
  std::string predictor_name;  // for its messages ("--tse-predictor P.pt")
  double tse_utc_offset_s = 0.0;
  std::string memory_state;  // --memory-state FILE (LoadPolicyMemory); empty: none
};

struct OneShotResult {
  control::Plan plan;
  TseReadResult tse;  // the snapshots read (the last one as planned on), rows, ignored
  std::size_t pings = 0;
  double now = 0.0;
  double latency_ms = 0.0;  // ControlPipeline::Update alone
};

// Every earlier snapshot of the TSE file is history for the bottleneck tracker, the
// latest one is planned on (after the predictor's forecast, when given). vsl::InputError
// naming file, row and column for bad files, and for a stale latest snapshot.
OneShotResult PlanOnce(control::ControlPipeline& pipeline, control::BufferPolicy* policy,
                       const control::ControlOptions& opts, const OneShotRequest& request);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_ONE_SHOT_H_
