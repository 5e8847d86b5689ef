#include "src/planner/planner_bench.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "src/io/config.h"
#include "src/planner/policy.h"
#include "src/util/str_printf.h"

namespace vsl::planner {

BenchInputs MakeBenchInputs(const control::ControlOptions& opts, int vehicles_per_lane,
                            int pings_per_vehicle) {
  BenchInputs in;
  const double t0 = 1700000000.0;
  const double L = opts.length_m();
  const double q0 = opts.start_m + 0.55 * L, q1 = opts.start_m + 0.65 * L;
  auto snapshot = [&](double t) {
    TseSnapshot s;
    s.time_s = t;
    s.source = "synthetic";
    for (double x = opts.start_m + 250.0; x <= opts.end_m; x += 500.0) {
      s.position_m.push_back(x);
      s.speed_mps.push_back(x >= q0 && x <= q1 ? 6.0 : 28.0);
    }
    return s;
  };
  const int k = opts.bottleneck.persistence_updates;
  for (int i = 0; i < k - 1; ++i) in.history.push_back(snapshot(t0 + 60.0 * i));
  in.latest = snapshot(t0 + 60.0 * (k - 1));
  in.now = in.latest.time_s + 30.0;
  const double dt = 2.0;
  for (std::size_t li = 0; li < opts.lane_nums.size(); ++li) {
    for (int v = 0; v < vehicles_per_lane; ++v) {
      const std::string id = "av" + std::to_string(li) + "_" + std::to_string(v);
      // Vehicles spread over the corridor, each driving for one window.
      double x = opts.start_m + L * (v + 0.5) / (vehicles_per_lane + 1);
      for (int p = 0; p < pings_per_vehicle; ++p) {
        const double speed = x >= q0 && x <= q1 ? 6.5 : 27.0;
        Ping ping;
        ping.vehicle_id = id;
        ping.time_s = in.now - dt * (pings_per_vehicle - p) + 1.0;
        ping.position_m = std::min(x, opts.end_m);
        ping.lane = opts.lane_nums[li];
        ping.speed_mps = speed;
        in.pings.push_back(ping);
        x += speed * dt;
      }
    }
  }
  return in;
}

void AdvanceBenchInputs(BenchInputs* in, double dt) {
  in->latest.time_s += dt;
  in->now += dt;
  for (Ping& p : in->pings) p.time_s += dt;
}

BenchPlanner MakeBenchPlanner(const control::ControlOptions& opts, const BenchInputs& in,
                              control::TargetMode mode) {
  BenchPlanner b;
  std::vector<double> off;
  if (mode == control::TargetMode::kDesign) {
    for (int i = 0; i <= 10; ++i) off.push_back(-2000.0 + 250.0 * i);
    const std::string path = (std::filesystem::temp_directory_path() /
                              ("vsl_bench_policy_" + std::to_string(::getpid()) + ".pt"))
                                 .string();
    WriteSyntheticPolicy(path, off, 0.05, 0.3);
    b.policy = TorchPolicy::Load(path);
    std::filesystem::remove(path);
  }
  b.pipeline = std::make_unique<control::ControlPipeline>(opts, mode, off);
  for (const TseSnapshot& s : in.history) b.pipeline->AddHistory(s);
  return b;
}

double BenchPlannerUpdateMs(const std::string& config_path, double seconds) {
  return RunPlannerBench(config_path, seconds, control::TargetMode::kDesign).update_ms;
}

PlannerBenchResult RunPlannerBench(const std::string& config_path, double seconds,
                                   control::TargetMode mode) {
  io::Config cfg = io::Config::LoadFile(config_path);
  const control::ControlOptions opts = control::ParseControlOptions(cfg);
  cfg.CheckAllKeysUsed();
  if (mode == control::TargetMode::kDesign) TorchPolicy::SetThreads(1);
  BenchInputs in = MakeBenchInputs(opts);
  BenchPlanner planner = MakeBenchPlanner(opts, in, mode);
  control::Plan plan;
  using Clock = std::chrono::steady_clock;
  // Warm-up (first forward call of a TorchScript module is slow: profiling executor).
  for (int i = 0; i < 20; ++i) {
    planner.Update(in, &plan);
    AdvanceBenchInputs(&in, 60.0);
  }
  PlannerBenchResult r;
  double total_s = 0.0, solve_ms = 0.0, solves = 0.0, iterations = 0.0;
  long count = 0;
  const auto start = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - start).count() < seconds || count < 10) {
    const auto a = Clock::now();
    planner.Update(in, &plan);
    total_s += std::chrono::duration<double>(Clock::now() - a).count();
    ++count;
    solve_ms += plan.mpc_solve_ms;
    solves += static_cast<double>(plan.mpc_solves);
    for (const control::LanePlan& L : plan.lanes) {
      if (!L.mpc) continue;
      if (L.mpc_reused_from_lane < 0) iterations += L.mpc->iterations;
      if (!L.mpc->used()) ++r.mpc_fallbacks;
    }
    AdvanceBenchInputs(&in, 60.0);
  }
  r.updates = count;
  r.update_ms = 1e3 * total_s / static_cast<double>(count);
  if (mode == control::TargetMode::kMpc) {
    r.mpc_solve_ms_per_update = solve_ms / static_cast<double>(count);
    r.mpc_solves_per_update = solves / static_cast<double>(count);
    r.mpc_solve_ms_per_solve = solves > 0 ? solve_ms / solves : 0.0;
    r.mpc_iterations_per_solve = solves > 0 ? iterations / solves : 0.0;
    if (!plan.lanes.empty() && plan.lanes[0].mpc) {
      r.mpc_status = control::MpcStatusName(plan.lanes[0].mpc->status);
      r.mpc_steps = plan.lanes[0].mpc->steps;
    }
  }
  return r;
}

std::string FormatPlannerBench(const std::string& config_path, control::TargetMode mode,
                               const PlannerBenchResult& r) {
  using util::StrPrintf;
  std::string s = StrPrintf("plan_update_ms=%.6g\n", r.update_ms);
  if (mode != control::TargetMode::kMpc)
    return s + StrPrintf("# planner: one update (15 km, 100 m grid, 3 lanes, fusion): %.3f ms\n",
                         r.update_ms);
  s += StrPrintf("mpc_solve_ms_per_update=%.6g\n", r.mpc_solve_ms_per_update);
  s += StrPrintf("mpc_solves_per_update=%.6g\n", r.mpc_solves_per_update);
  s += StrPrintf("mpc_solve_ms_per_solve=%.6g\n", r.mpc_solve_ms_per_solve);
  s += StrPrintf("mpc_iterations_per_solve=%.6g\n", r.mpc_iterations_per_solve);
  s += StrPrintf("mpc_steps=%zu\n", r.mpc_steps);
  s += StrPrintf("mpc_status=%s\n", r.mpc_status.c_str());
  s += StrPrintf("mpc_fallbacks=%ld\n", r.mpc_fallbacks);
  s += StrPrintf(
      "# planner (mpc): %s, %ld updates (15 km, 3 lanes, fusion): %.3f ms per update, "
      "of which QP solve %.3f ms (%.3g solves of %.3f ms, %.3g Ipopt iterations, "
      "%zu time steps; lanes with the same smoothed profile share one)\n",
      config_path.c_str(), r.updates, r.update_ms, r.mpc_solve_ms_per_update,
      r.mpc_solves_per_update, r.mpc_solve_ms_per_solve, r.mpc_iterations_per_solve, r.mpc_steps);
  return s;
}

}  // namespace vsl::planner
