// One-shot planning (one_shot.h), the order of DESIGN.md section 8: controller, policy and
// its corridor check; then TSE, pings, freshness, prediction, history and the update.
#include "src/planner/one_shot.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include "src/control/observation_memory.h"
#include "src/control/tse.h"
#include "src/planner/frontier_predictor.h"
#include "src/planner/policy.h"
#include "src/planner/service.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::planner {

control::ControllerSpec ParsePlanController(const std::string& controller, bool have_policy) {
  const control::ControllerSpec spec = control::ParseController(controller, "--controller");
  if (spec.kind == control::ControllerKind::kNone || spec.kind == control::ControllerKind::kSweep)
    throw InputError("--controller " + controller +
                     ": vsl plan plans with policy, constant:<rho_b>, constant:off or mpc");
  if (spec.needs_policy() && !have_policy)
    throw InputError("--policy is required (or --controller mpc | constant:<rho_b>)");
  return spec;
}

PlannerSetup SetUpPlanner(const control::ControlOptions& opts,
                          const control::ControllerSpec& controller, const std::string& policy_path,
                          std::shared_ptr<control::BufferPolicy> policy) {
  PlannerSetup s;
  s.controller = controller;
  if (controller.needs_policy()) {
    if (policy) {
      s.policy = std::move(policy);
    } else {
      if (policy_path.empty())
        throw InputError("--policy is required (or --controller mpc | constant:<rho_b>)");
      TorchPolicy::SetThreads(1);
      s.policy = TorchPolicy::Load(policy_path);
    }
  } else if (controller.kind == control::ControllerKind::kConstant) {
    s.policy = std::make_shared<control::ConstantPolicy>(controller.rho_b);
  }
  // A policy with observation memory (issue 27) plans through its memory: the pipeline
  // hands it plain rows.
  s.policy = control::WithMemory(std::move(s.policy));
  if (s.policy) control::CheckPolicyCompatible(*s.policy, opts, s.policy->Describe());
  return s;
}

control::ControlPipeline MakePlannerPipeline(const control::ControlOptions& opts,
                                             const PlannerSetup& setup) {
  return control::ControlPipeline(
      opts, setup.controller.target_mode(),
      setup.policy ? setup.policy->obs_positions_m() : std::vector<double>{});
}

void LoadPolicyMemory(control::BufferPolicy* policy, const std::string& path) {
  auto* m = dynamic_cast<control::MemoryPolicy*>(policy);
  if (m == nullptr || path.empty() || !std::filesystem::exists(path)) return;
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) throw InputError("--memory-state " + path + ": cannot read");
  m->LoadState(text.str(), "--memory-state " + path);
}

void SavePolicyMemory(const control::BufferPolicy* policy, const std::string& path) {
  const auto* m = dynamic_cast<const control::MemoryPolicy*>(policy);
  if (m == nullptr || path.empty()) return;
  util::WriteFileAtomic(path, m->SaveState());
}

OneShotResult PlanOnce(control::ControlPipeline& pipeline, control::BufferPolicy* policy,
                       const control::ControlOptions& opts, const OneShotRequest& request) {
  OneShotResult r;
  r.tse = ReadTseCsv(request.tse_path, opts);
  std::vector<Ping> pings;
  if (!request.pings_path.empty()) pings = ReadPingsCsv(request.pings_path, opts);
  r.pings = pings.size();
  r.now = request.now ? *request.now : UnixNow();
  control::CheckFresh(r.tse.snapshots.back(), r.now, opts.max_snapshot_age_s);
  // Prediction before the design: the latest snapshot becomes its forecast; the earlier ones
  // stay as measured for the bottleneck tracker's history.
  if (request.predictor)
    r.tse.snapshots.back() = PredictSnapshot(*request.predictor, r.tse.snapshots,
                                             request.tse_utc_offset_s, request.predictor_name);
  for (std::size_t i = 0; i + 1 < r.tse.snapshots.size(); ++i)
    pipeline.AddHistory(r.tse.snapshots[i]);
  LoadPolicyMemory(policy, request.memory_state);
  const auto t0 = std::chrono::steady_clock::now();
  r.plan = pipeline.Update(r.tse.snapshots.back(), pings, r.now, policy);
  r.latency_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  SavePolicyMemory(policy, request.memory_state);
  return r;
}

}  // namespace vsl::planner
