// `vsl plan`: the runtime speed planner (DESIGN.md sections 4 and 8; src/planner).
//
//   vsl plan --policy P --tse T.csv [--pings V.csv] --config F --out speed_planner.json
//            [--out-profile P.h5|P.csv] [--set k=v]... [--now UNIX_TIME]
//   vsl plan --policy P --watch DIR [--pings V.csv] --config F --out speed_planner.json
//            [--poll-s S] [--max-plans N | --once] ...
//   vsl plan --controller mpc --tse T.csv ... (or --watch DIR ...): the optimal (MPC)
//            planner's target (src/control/mpc_planner.h, config table [mpc]); no --policy.
//   vsl plan --controller constant:<rho_b> ...: the pipeline with a constant rho_b.
//   vsl plan --controller constant:off ...: no buffer at any site (target = smoothed TSE).
// A policy whose archive says its range includes "off" (rho_b_off_above, issue 26) is read
// as the env read it (control::RhoBOfAction). [guard] enabled = true (with [analysis]
// dropped_discharge_veh_per_s) lays a buffer only where the sites' bound is positive; the
// decision is logged per site and written to the profile (guard_open).
// The plan is the control layer's (src/control/pipeline.h), the same code the RL env
// trains on; src/planner only loads the policy and writes the files.
//   --tse-predictor P.pt (one-shot only): the latest snapshot is replaced by the TSE
//            predictor's forecast horizon_s ahead (src/planner/frontier_predictor.h
//            PredictSnapshot) before fusion and design.
//
// One-shot: every earlier snapshot of T.csv is history for the bottleneck tracker, the
// latest one is planned on. Bad input -> exit 2 naming file, row and column; no output
// is touched. Service (--watch): see src/planner/service.h; SIGINT/SIGTERM stop it with
// exit 0.
#include <CLI/CLI.hpp>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "src/control/controller.h"
#include "src/control/pipeline.h"
#include "src/io/config.h"
#include "src/planner/frontier_predictor.h"
#include "src/planner/one_shot.h"
#include "src/planner/plan_log.h"
#include "src/planner/plan_output.h"
#include "src/planner/policy.h"
#include "src/planner/service.h"
#include "src/planner/tse_io.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

volatile std::sig_atomic_t g_stop = 0;
void PlanStopHandler(int) { g_stop = 1; }

// The command line of `vsl plan` (the header comment).
struct PlanArgs {
  std::string policy_path, tse_path, pings_path, config_path, out_path, profile_path, watch_dir;
  std::vector<std::string> sets;
  std::optional<double> now_opt;
  double poll_s = 0.5;
  long max_plans = 0;
  bool once = false;
  std::string demo_policy;
  std::string controller_name = "policy";
  std::string tse_predictor;
  double tse_utc_offset_s = 0.0;
  std::string memory_state;
};

void AddPlanOptions(CLI::App& app, PlanArgs& a) {
  app.add_option("--controller", a.controller_name,
                 "policy: buffer design with the policy's rho_b (default); constant:<rho_b>: "
                 "with a constant rho_b; constant:off: no buffer; mpc: the optimal (ETA + QP) "
                 "planner's target");
  app.add_option("--policy", a.policy_path,
                 "TorchScript policy (vsl export); required with policy");
  auto* tse_opt = app.add_option("--tse", a.tse_path, "segment speeds time_s,position_m,speed_mps");
  app.add_option("--pings", a.pings_path,
                 "vehicle pings vehicle_id,time_s,position_m,lane,speed_mps (fusion)");
  app.add_option("--config", a.config_path, "planner config (TOML); required");
  app.add_option("--out", a.out_path, "speed_planner.json (replaced atomically); required");
  app.add_option("--write-demo-policy", a.demo_policy,
                 "write a synthetic TorchScript policy that honours the policy contract "
                 "(11 obs points -2000..500 m, rho_b in [0.05, 0.3]) for smoke tests, and exit");
  app.add_option("--out-profile", a.profile_path, "every stage per lane: .h5 or .csv");
  app.add_option("--set", a.sets, "dotted.key=value config override");
  app.add_option("--now", a.now_opt, "plan time, Unix s (default: wall clock)");
  app.add_option("--tse-predictor", a.tse_predictor,
                 "TSE predictor (vsl tse export): the latest snapshot is replaced by its forecast "
                 "horizon_s ahead before the design (paper, Prediction Module)");
  app.add_option("--tse-utc-offset-s", a.tse_utc_offset_s,
                 "local time - UTC (s) for the predictor's time-of-day input (default 0)");
  app.add_option("--memory-state", a.memory_state,
                 "a policy with observation memory: its memory, kept across runs (read if "
                 "present, replaced atomically after each plan)");
  auto* watch_opt =
      app.add_option("--watch", a.watch_dir, "service mode: re-plan on new TSE files in DIR");
  app.add_option("--poll-s", a.poll_s, "service mode: poll interval (s)")
      ->check(CLI::Range(0.001, 3600.0));
  app.add_option("--max-plans", a.max_plans, "service mode: stop after N plans (0 = never)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--once", a.once, "service mode: one pass over DIR, then exit");
  tse_opt->excludes(watch_opt);
}

// --watch: the service until SIGINT / SIGTERM (or --once / --max-plans).
void RunWatch(const PlanArgs& a, control::ControlPipeline& sp, control::BufferPolicy* policy,
              const std::string& config_toml) {
  planner::ServiceOptions so;
  so.watch_dir = a.watch_dir;
  so.pings_path = a.pings_path;
  so.out_json = a.out_path;
  so.out_profile = a.profile_path;
  so.config_toml = config_toml;
  so.poll_s = a.poll_s;
  so.max_plans = a.max_plans;
  so.once = a.once;
  so.fixed_now = a.now_opt;
  so.memory_state = a.memory_state;
  struct sigaction sa {};
  sa.sa_handler = PlanStopHandler;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  planner::RunPlannerService(sp, policy, so, &g_stop, stderr);
}

}  // namespace

int RunPlan(int argc, char** argv) {
  CLI::App app{
      "Runtime speed planner: INRIX-like TSE (+ vehicle pings) in, CIRCLES "
      "speed_planner.json out",
      "vsl plan"};
  PlanArgs a;
  AddPlanOptions(app, a);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }
  if (!a.demo_policy.empty()) {
    std::vector<double> off;
    for (int i = 0; i <= 10; ++i) off.push_back(-2000.0 + 250.0 * i);
    util::CheckOutputPathWritable(a.demo_policy, "--write-demo-policy");
    planner::WriteSyntheticPolicy(a.demo_policy, off, 0.05, 0.3);
    return 0;
  }
  const control::ControllerSpec controller =
      planner::ParsePlanController(a.controller_name, !a.policy_path.empty());
  if (a.config_path.empty()) throw InputError("--config is required");
  if (a.out_path.empty()) throw InputError("--out is required");
  if (a.tse_path.empty() && a.watch_dir.empty())
    throw InputError("one of --tse FILE or --watch DIR is required");
  if (a.watch_dir.empty() && (a.once || a.max_plans > 0))
    throw InputError("--once and --max-plans only apply with --watch");
  if (a.now_opt && !std::isfinite(*a.now_opt)) throw InputError("--now must be finite");

  io::Config cfg = io::Config::LoadFile(a.config_path, a.sets);
  const control::ControlOptions opts = control::ParseControlOptions(cfg);
  cfg.CheckAllKeysUsed();
  util::CheckOutputPathWritable(a.out_path, "--out");
  if (!a.profile_path.empty()) {
    planner::ProfileFormatFor(a.profile_path, "--out-profile");
    util::CheckOutputPathWritable(a.profile_path, "--out-profile");
  }

  std::shared_ptr<tse::FramePredictor> predictor;
  if (!a.tse_predictor.empty()) {
    if (!a.watch_dir.empty()) throw InputError("--tse-predictor is not supported with --watch yet");
    if (!std::isfinite(a.tse_utc_offset_s)) throw InputError("--tse-utc-offset-s must be finite");
    predictor = planner::LoadTsePredictor(a.tse_predictor);
    std::fprintf(stderr, "vsl plan: TSE predictor %s\n", predictor->Describe().c_str());
  }
  const planner::PlannerSetup setup = planner::SetUpPlanner(opts, controller, a.policy_path);
  const std::shared_ptr<control::BufferPolicy>& policy = setup.policy;
  if (!controller.needs_policy() && !a.policy_path.empty())
    std::fprintf(stderr, "vsl plan: --policy is not used with --controller %s\n",
                 controller.name.c_str());
  control::ControlPipeline sp = planner::MakePlannerPipeline(opts, setup);
  std::fprintf(stderr, "%s", planner::PlannerLogLine(policy.get(), opts).c_str());
  if (!a.watch_dir.empty()) {
    RunWatch(a, sp, policy.get(), cfg.ToToml());
    return 0;
  }

  planner::OneShotRequest request;
  request.tse_path = a.tse_path;
  request.pings_path = a.pings_path;
  request.now = a.now_opt;
  request.predictor = predictor;
  request.predictor_name = "--tse-predictor " + a.tse_predictor;
  request.tse_utc_offset_s = a.tse_utc_offset_s;
  request.memory_state = a.memory_state;
  const planner::OneShotResult shot = planner::PlanOnce(sp, policy.get(), opts, request);
  std::fprintf(stderr, "%s", planner::TseReadLog(shot.tse, opts, a.tse_path).c_str());
  if (!shot.plan.policy_note.empty())
    std::fprintf(stderr, "vsl plan: warning: %s\n", shot.plan.policy_note.c_str());
  planner::WritePlanOutputs(shot.plan, a.out_path, a.profile_path, cfg.ToToml());
  std::fprintf(stderr, "%s", planner::OneShotLog(shot, a.pings_path, a.out_path).c_str());
  return 0;
}

}  // namespace vsl::tools
