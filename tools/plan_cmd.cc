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
#include "src/io/atomic_file.h"
#include "src/io/config.h"
#include "src/model/input_error.h"
#include "src/planner/frontier_predictor.h"
#include "src/planner/one_shot.h"
#include "src/planner/plan_output.h"
#include "src/planner/policy.h"
#include "src/planner/service.h"
#include "src/planner/tse_io.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

volatile std::sig_atomic_t g_stop = 0;
void PlanStopHandler(int) { g_stop = 1; }

}  // namespace

int RunPlan(int argc, char** argv) {
  CLI::App app{
      "Runtime speed planner: INRIX-like TSE (+ vehicle pings) in, CIRCLES "
      "speed_planner.json out",
      "vsl plan"};
  std::string policy_path, tse_path, pings_path, config_path, out_path, profile_path, watch_dir;
  std::vector<std::string> sets;
  std::optional<double> now_opt;
  double poll_s = 0.5;
  long max_plans = 0;
  bool once = false;
  std::string demo_policy;
  std::string controller_name = "policy";
  app.add_option("--controller", controller_name,
                 "policy: buffer design with the policy's rho_b (default); constant:<rho_b>: "
                 "with a constant rho_b; constant:off: no buffer; mpc: the optimal (ETA + QP) "
                 "planner's target");
  app.add_option("--policy", policy_path, "TorchScript policy (vsl export); required with policy");
  auto* tse_opt = app.add_option("--tse", tse_path, "segment speeds time_s,position_m,speed_mps");
  app.add_option("--pings", pings_path,
                 "vehicle pings vehicle_id,time_s,position_m,lane,speed_mps (fusion)");
  app.add_option("--config", config_path, "planner config (TOML); required");
  app.add_option("--out", out_path, "speed_planner.json (replaced atomically); required");
  app.add_option("--write-demo-policy", demo_policy,
                 "write a synthetic TorchScript policy that honours the policy contract "
                 "(11 obs points -2000..500 m, rho_b in [0.05, 0.3]) for smoke tests, and exit");
  app.add_option("--out-profile", profile_path, "every stage per lane: .h5 or .csv");
  app.add_option("--set", sets, "dotted.key=value config override");
  app.add_option("--now", now_opt, "plan time, Unix s (default: wall clock)");
  std::string tse_predictor;
  double tse_utc_offset_s = 0.0;
  app.add_option("--tse-predictor", tse_predictor,
                 "TSE predictor (vsl tse export): the latest snapshot is replaced by its forecast "
                 "horizon_s ahead before the design (paper, Prediction Module)");
  app.add_option("--tse-utc-offset-s", tse_utc_offset_s,
                 "local time - UTC (s) for the predictor's time-of-day input (default 0)");
  std::string memory_state;
  app.add_option("--memory-state", memory_state,
                 "a policy with observation memory: its memory, kept across runs (read if "
                 "present, replaced atomically after each plan)");
  auto* watch_opt =
      app.add_option("--watch", watch_dir, "service mode: re-plan on new TSE files in DIR");
  app.add_option("--poll-s", poll_s, "service mode: poll interval (s)")
      ->check(CLI::Range(0.001, 3600.0));
  app.add_option("--max-plans", max_plans, "service mode: stop after N plans (0 = never)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--once", once, "service mode: one pass over DIR, then exit");
  tse_opt->excludes(watch_opt);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }
  if (!demo_policy.empty()) {
    std::vector<double> off;
    for (int i = 0; i <= 10; ++i) off.push_back(-2000.0 + 250.0 * i);
    io::CheckOutputPathWritable(demo_policy, "--write-demo-policy");
    planner::WriteSyntheticPolicy(demo_policy, off, 0.05, 0.3);
    return 0;
  }
  const control::ControllerSpec controller =
      planner::ParsePlanController(controller_name, !policy_path.empty());
  if (config_path.empty()) throw InputError("--config is required");
  if (out_path.empty()) throw InputError("--out is required");
  if (tse_path.empty() && watch_dir.empty())
    throw InputError("one of --tse FILE or --watch DIR is required");
  if (watch_dir.empty() && (once || max_plans > 0))
    throw InputError("--once and --max-plans only apply with --watch");
  if (now_opt && !std::isfinite(*now_opt)) throw InputError("--now must be finite");

  io::Config cfg = io::Config::LoadFile(config_path, sets);
  const control::ControlOptions opts = control::ParseControlOptions(cfg);
  cfg.CheckAllKeysUsed();
  io::CheckOutputPathWritable(out_path, "--out");
  if (!profile_path.empty()) {
    planner::ProfileFormatFor(profile_path, "--out-profile");
    io::CheckOutputPathWritable(profile_path, "--out-profile");
  }

  std::shared_ptr<tse::FramePredictor> predictor;
  if (!tse_predictor.empty()) {
    if (!watch_dir.empty()) throw InputError("--tse-predictor is not supported with --watch yet");
    if (!std::isfinite(tse_utc_offset_s)) throw InputError("--tse-utc-offset-s must be finite");
    predictor = planner::LoadTsePredictor(tse_predictor);
    std::fprintf(stderr, "vsl plan: TSE predictor %s\n", predictor->Describe().c_str());
  }
  const planner::PlannerSetup setup = planner::SetUpPlanner(opts, controller, policy_path);
  const std::shared_ptr<control::BufferPolicy>& policy = setup.policy;
  if (!controller.needs_policy() && !policy_path.empty())
    std::fprintf(stderr, "vsl plan: --policy is not used with --controller %s\n",
                 controller.name.c_str());
  control::ControlPipeline sp = planner::MakePlannerPipeline(opts, setup);
  if (policy) {
    std::fprintf(stderr, "vsl plan: policy %s\n", policy->Describe().c_str());
  } else {
    const control::MpcOptions& m = opts.mpc;
    std::fprintf(stderr,
                 "vsl plan: planner mpc (Ipopt QP): d_max %g m, speeds [%g, %g] m/s, horizon "
                 "%g m, time step %g s\n",
                 m.d_max_m, m.v_min_mps, m.v_max_mps, m.horizon_m, m.time_step_s);
  }

  if (!watch_dir.empty()) {
    planner::ServiceOptions so;
    so.watch_dir = watch_dir;
    so.pings_path = pings_path;
    so.out_json = out_path;
    so.out_profile = profile_path;
    so.config_toml = cfg.ToToml();
    so.poll_s = poll_s;
    so.max_plans = max_plans;
    so.once = once;
    so.fixed_now = now_opt;
    so.memory_state = memory_state;
    struct sigaction sa {};
    sa.sa_handler = PlanStopHandler;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    planner::RunPlannerService(sp, policy.get(), so, &g_stop, stderr);
    return 0;
  }

  planner::OneShotRequest request;
  request.tse_path = tse_path;
  request.pings_path = pings_path;
  request.now = now_opt;
  request.predictor = predictor;
  request.predictor_name = "--tse-predictor " + tse_predictor;
  request.tse_utc_offset_s = tse_utc_offset_s;
  request.memory_state = memory_state;
  const planner::OneShotResult shot = planner::PlanOnce(sp, policy.get(), opts, request);
  const planner::TseReadResult& tse = shot.tse;
  if (tse.ignored_outside > 0)
    std::fprintf(stderr, "vsl plan: %s: ignored %zu of %zu rows outside the corridor [%g, %g]\n",
                 tse_path.c_str(), tse.ignored_outside, tse.rows, opts.start_m, opts.end_m);
  const control::Plan& plan = shot.plan;
  const double ms = shot.latency_ms;
  if (!plan.policy_note.empty())
    std::fprintf(stderr, "vsl plan: warning: %s\n", plan.policy_note.c_str());
  planner::WritePlanOutputs(plan, out_path, profile_path, cfg.ToToml());
  const auto& f = plan.fusion;
  if (!pings_path.empty())
    std::fprintf(stderr,
                 "vsl plan: pings: %zu used (%zu vehicles), ignored %zu outside the window, "
                 "%zu outside the corridor, %zu on unknown lanes\n",
                 f.pings_used, f.vehicles, f.pings_outside_window, f.pings_outside_corridor,
                 f.pings_unknown_lane);
  for (const auto& l : plan.lanes) {
    if (l.mpc) {
      if (l.mpc_reused_from_lane >= 0)
        std::fprintf(stderr, "vsl plan: lane %d: mpc plan of lane %d (same smoothed profile)\n",
                     l.lane_num, l.mpc_reused_from_lane);
      else
        std::fprintf(stderr, "vsl plan: lane %d: mpc %s (%.3f ms)\n", l.lane_num,
                     l.mpc->message.c_str(), l.mpc->solve_ms);
      continue;
    }
    for (const control::Site& site : l.sites) {
      // The guard's decision (issue 26), only where it is on: the log reads as before.
      std::string guard;
      if (plan.guard)
        guard = std::string(", guard_open=") + (site.guard_open ? "1" : "0") + " (rate bound " +
                FormatValue(plan.guard->rate_gain_veh_per_s) + " veh/s" +
                (plan.guard->platoon_locks ? ", platoon lock" : "") + ")";
      std::fprintf(stderr,
                   "vsl plan: lane %d: %s bottleneck at %.1f m, rho_b %.4g veh/m, "
                   "%s, buffer [%.1f, %.1f] m, deceleration from %.1f m%s\n",
                   l.lane_num, site.known ? "known" : "standing", site.x_m, site.rho_b_veh_per_m,
                   design::DesignStatusName(site.design.status), site.design.buffer_start_m,
                   site.design.x_bn_m, site.design.decel_start_m, guard.c_str());
    }
  }
  std::fprintf(stderr,
               "vsl plan: wrote %s (%zu snapshots, %zu lanes x %zu points) policy_queries=%zu "
               "latency_ms=%.3f\n",
               out_path.c_str(), tse.snapshots.size(), plan.lanes.size(), plan.grid_x.size(),
               plan.policy_queries, ms);
  return 0;
}

}  // namespace vsl::tools
