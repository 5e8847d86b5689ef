// `vsl microsim`: the paper's numerical experiment in SUMO (src/microsim, libsumo) with the
// control layer in the loop (src/closed_loop: the same pipeline as `vsl plan` and the env).
//
//   vsl microsim --config configs/microsim.toml --controller none|policy|mpc|sweep|constant:<rho_b>
//                (or constant:off: no buffer, the target is the smoothed TSE; issue 26)
//                [--controller ...] [--policy P.pt] [--seed S | --seeds 1,2,3] [--jobs N]
//                [--set k=v]... [--no-figures] --out M.h5
//
// One run (one controller, one seed) runs in this process and writes --out. Several runs
// (several --controller and/or --seeds) run as child processes of this binary, --jobs at a
// time (libsumo runs one simulation per process), each writing <out stem>.<c>.s<seed>.h5;
// --out then holds the summary (/runs). Bad input (config, controller, policy, output
// path) -> exit 2 before anything runs or is written.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "src/closed_loop/microsim_config.h"
#include "src/closed_loop/microsim_loop.h"
#include "src/closed_loop/process_pool.h"
#include "src/control/controller.h"
#include "src/io/config.h"
#include "src/microsim/output.h"
#include "src/planner/policy.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

std::vector<int64_t> ParseSeeds(const std::string& s) {
  std::vector<int64_t> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const long long v = std::strtoll(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || v < 0 || v > 2147483647)
      throw InputError("--seeds: expected a comma-separated list of integers in [0, 2^31), got '" +
                       s + "'");
    if (std::find(out.begin(), out.end(), v) != out.end())
      throw InputError("--seeds: seed " + item + " given twice");
    out.push_back(v);
  }
  if (out.empty()) throw InputError("--seeds: empty list");
  return out;
}

std::string Stem(const std::string& out) {
  const std::string ext = ".h5";
  if (out.size() > ext.size() && out.compare(out.size() - ext.size(), ext.size(), ext) == 0)
    return out.substr(0, out.size() - ext.size());
  return out;
}

void PrintTiming(const std::string& c, int64_t seed, const microsim::RunMetrics& m,
                 const microsim::RunCounts& k, double wall_s) {
  std::printf(
      "timing controller=%s seed=%lld wall_s=%.2f vehicle_steps=%lld "
      "vehicle_steps_per_s=%.4g departed=%lld pending_end=%lld pending_max=%lld\n",
      c.c_str(), static_cast<long long>(seed), wall_s, static_cast<long long>(m.vehicle_steps),
      wall_s > 0.0 ? static_cast<double>(m.vehicle_steps) / wall_s : 0.0,
      static_cast<long long>(k.departed), static_cast<long long>(k.pending_end),
      static_cast<long long>(k.pending_max));
  std::printf(
      "safety controller=%s seed=%lld collisions=%lld emergency_braking_av=%lld "
      "emergency_braking_human=%lld emergency_braking_severe=%lld emergency_stops=%lld "
      "max_decel_av_mps2=%.2f max_decel_human_mps2=%.2f collisions_av_collider=%lld "
      "collisions_av_victim=%lld failsafe_steps=%lld lane_change_steps=%lld halted_end=%lld "
      "zone_forced_steps=%lld zone_follow_steps=%lld\n",
      c.c_str(), static_cast<long long>(seed), static_cast<long long>(k.collisions),
      static_cast<long long>(k.emergency_braking_av),
      static_cast<long long>(k.emergency_braking_human),
      static_cast<long long>(k.emergency_braking_severe), static_cast<long long>(k.emergency_stops),
      k.max_decel_av_mps2, k.max_decel_human_mps2, static_cast<long long>(k.collisions_av_collider),
      static_cast<long long>(k.collisions_av_victim), static_cast<long long>(k.failsafe_steps),
      static_cast<long long>(k.lane_change_steps), static_cast<long long>(k.halted_end),
      static_cast<long long>(k.zone_forced_steps), static_cast<long long>(k.zone_follow_steps));
}

}  // namespace

int RunMicrosim(int argc, char** argv) {
  CLI::App app{
      "The paper's numerical experiment in SUMO (libsumo): IDM humans, AVs that "
      "follow the control layer's targets, a weaving-zone bottleneck; the paper's metrics",
      "vsl microsim"};
  std::string config_path, out_path, policy_path, seeds_str;
  std::vector<std::string> sets, controller_strs;
  int64_t seed = 1;
  int jobs = 0, sweep_points = 0;
  bool no_figures = false, quiet = false;
  app.add_option("--config", config_path, "microsim config (TOML), e.g. configs/microsim.toml");
  app.add_option(
      "--controller", controller_strs,
      "none | policy | mpc | sweep | constant:<rho_b> | constant:off (repeatable; rho_b in the "
      "policy's training units, veh/m over policy.lane_scale lanes)");
  app.add_option("--policy", policy_path, "TorchScript policy (vsl export); needed by policy");
  auto* seed_opt = app.add_option("--seed", seed, "SUMO seed of a single run (default 1)");
  auto* seeds_opt = app.add_option("--seeds", seeds_str, "comma-separated seeds, one process each");
  seed_opt->excludes(seeds_opt);
  app.add_option("--jobs", jobs, "parallel runs (default: one per core)")
      ->check(CLI::Range(0, 256));
  app.add_option("--sweep-points", sweep_points,
                 "constants of --controller sweep over [action] (default 7)")
      ->check(CLI::Range(0, 1000));
  app.add_option("--set", sets, "dotted.key=value config override");
  app.add_option("--out", out_path, "HDF5 record (one run) or summary (several runs)");
  app.add_flag("--no-figures", no_figures, "skip the PNG figures");
  app.add_flag("--quiet", quiet, "no comparison table (the machine-readable lines only)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }
  if (config_path.empty()) throw InputError("--config is required");
  if (out_path.empty()) throw InputError("--out is required");
  if (controller_strs.empty())
    throw InputError("--controller is required (none, policy, mpc, sweep or constant:<rho_b>)");
  const std::vector<int64_t> seeds =
      seeds_str.empty() ? std::vector<int64_t>{seed} : ParseSeeds(seeds_str);
  if (seed < 0 || seed > 2147483647) throw InputError("--seed must be in [0, 2^31)");

  closed_loop::LoopSetup setup;
  io::Config cfg = io::Config::LoadFile(config_path, sets);
  setup.sim = microsim::ParseMicrosimOptions(cfg);
  // [action]: the bounds of sweep and of constants, in the policy's training units, and the
  // "off" band (issue 26: sweep adds constant:off, the guard is on by default).
  const closed_loop::MicrosimAction action = closed_loop::ParseMicrosimAction(cfg);
  const double rho_lo = action.rho_b_min_veh_per_m, rho_hi = action.rho_b_max_veh_per_m;
  setup.plan = closed_loop::ParseMicrosimPlan(cfg, setup.sim, action);
  if (auto t = cfg.root().GetTable("policy"))
    setup.lane_scale = t->CheckRangeOpen("lane_scale", t->GetDouble("lane_scale", 4.0), 0.0, 1e3);
  cfg.IgnoreTables({"analysis"});  // `vsl analyze`'s (tools/analyze_cmd.cc), and the guard's
  cfg.CheckAllKeysUsed();
  const std::string config_toml = cfg.ToToml();
  setup.Validate(config_path);
  if (no_figures) setup.sim.output.figures = false;

  std::vector<control::ControllerSpec> controllers;
  for (const control::ControllerSpec& c :
       control::ParseControllers(controller_strs, "--controller")) {
    if (c.kind == control::ControllerKind::kSweep && !(rho_hi > rho_lo))
      throw InputError("--controller sweep: " + config_path +
                       " needs an [action] table with rho_b_min_veh_per_m < rho_b_max_veh_per_m");
    for (const control::ControllerSpec& e :
         control::ExpandSweep(c, rho_lo, rho_hi, sweep_points > 0 ? sweep_points : 7,
                              "--sweep-points", action.off_band_veh_per_m > 0.0)) {
      if (rho_hi > rho_lo)
        control::CheckConstantInBounds(
            e, rho_lo, rho_hi,
            "action.rho_b_min_veh_per_m / rho_b_max_veh_per_m of " + config_path);
      for (const control::ControllerSpec& d : controllers)
        if (d.name == e.name) throw InputError("--controller " + e.name + " given twice");
      controllers.push_back(e);
    }
  }
  if (!setup.sim.av.probe_speeds_mps.empty())
    for (const auto& c : controllers)
      if (c.kind != control::ControllerKind::kNone)
        throw InputError(config_path +
                         ": key 'av.probe_speeds_mps': probe runs fix every AV's "
                         "target; use --controller none, not " +
                         c.name);
  const bool need_policy = std::any_of(controllers.begin(), controllers.end(),
                                       [](const auto& c) { return c.needs_policy(); });
  if (need_policy && policy_path.empty())
    throw InputError("--policy is required with --controller policy");
  if (!need_policy && !policy_path.empty())
    std::fprintf(stderr, "vsl microsim: --policy is not used without --controller policy\n");
  std::shared_ptr<control::BufferPolicy> learned;
  if (need_policy) {
    planner::TorchPolicy::SetThreads(1);
    learned = planner::TorchPolicy::Load(policy_path);
  }
  // Every controller's policy is checked against the corridor before anything runs.
  for (const auto& c : controllers) closed_loop::PolicyFor(setup, c, learned);
  util::CheckOutputPathWritable(out_path, "--out");
  const std::string stem = Stem(out_path);

  // One run: in this process.
  if (controllers.size() == 1 && seeds.size() == 1) {
    const control::ControllerSpec& c = controllers[0];
    if (learned) std::fprintf(stderr, "vsl microsim: policy %s\n", learned->Describe().c_str());
    closed_loop::ScratchDir work("vsl_microsim");
    microsim::RunRecord r = closed_loop::RunClosedLoop(
        setup, c, closed_loop::PolicyFor(setup, c, learned), seeds[0], work.path());
    microsim::WriteRunH5(out_path, r, config_toml);
    if (setup.sim.output.figures) microsim::WriteRunFigures(stem, r);
    std::printf("%s\n", microsim::FormatMetricsLine(c.name, r.metrics).c_str());
    PrintTiming(c.name, r.seed, r.metrics, r.counts, r.wall_s);
    if (!quiet) {
      microsim::ControllerRuns row{c.name, {r.seed}, {r.metrics}};
      std::printf("\n%s",
                  microsim::FormatComparisonTable({row}, setup.sim.output.paper_table).c_str());
    }
    std::fprintf(stderr, "vsl microsim: wrote %s%s\n", out_path.c_str(),
                 setup.sim.output.figures ? (" and " + stem + ".{speed,edie}.png").c_str() : "");
    return 0;
  }

  // Several runs: one child process per (controller, seed), --jobs at a time.
  closed_loop::ScratchDir logs("vsl_microsim_logs");
  const std::string self = closed_loop::SelfExecutable();
  std::vector<closed_loop::ChildJob> all;
  struct RunOf {
    std::string controller, out;
    int64_t seed;
  };
  std::vector<RunOf> runs;
  for (const auto& c : controllers)
    for (int64_t sd : seeds) {
      const std::string name = c.tag() + ".s" + std::to_string(sd);
      closed_loop::ChildJob j;
      j.argv = {self,     "microsim", "--config",         config_path, "--controller",
                c.name,   "--seed",   std::to_string(sd), "--out",     stem + "." + name + ".h5",
                "--quiet"};
      for (const auto& st : sets) {
        j.argv.push_back("--set");
        j.argv.push_back(st);
      }
      if (c.needs_policy()) {
        j.argv.push_back("--policy");
        j.argv.push_back(policy_path);
      }
      if (no_figures) j.argv.push_back("--no-figures");
      j.log_path = logs.path() + "/" + name + ".log";
      all.push_back(std::move(j));
      runs.push_back({c.name, stem + "." + name + ".h5", sd});
    }
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int par = std::min<int>(static_cast<int>(all.size()), jobs > 0 ? jobs : cores);
  std::fprintf(stderr, "vsl microsim: %zu runs, %d at a time\n", all.size(), par);
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t failed = 0;
  closed_loop::RunProcessPool(&all, par, [&](const closed_loop::ChildJob& j) {
    const std::size_t k = static_cast<std::size_t>(&j - all.data());
    if (!j.ok()) ++failed;
    std::fprintf(stderr, "vsl microsim: %s seed %lld %s\n", runs[k].controller.c_str(),
                 static_cast<long long>(runs[k].seed), j.ok() ? "done" : "FAILED");
  });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (failed > 0) {
    for (std::size_t k = 0; k < all.size(); ++k)
      if (!all[k].ok())
        std::fprintf(stderr, "vsl microsim: run %s seed %lld failed; its output:\n%s\n",
                     runs[k].controller.c_str(), static_cast<long long>(runs[k].seed),
                     all[k].Log().c_str());
    throw std::runtime_error(std::to_string(failed) + " of " + std::to_string(all.size()) +
                             " runs failed");
  }
  std::vector<microsim::ControllerRuns> rows;
  std::vector<std::string> files;
  for (const auto& c : controllers) rows.push_back({c.name, {}, {}});
  for (const RunOf& r : runs) {
    double w = 0.0;
    microsim::RunCounts k;
    const microsim::RunMetrics m = microsim::ReadRunMetrics(r.out, &w, &k);
    for (auto& row : rows)
      if (row.controller == r.controller) {
        row.seeds.push_back(r.seed);
        row.runs.push_back(m);
      }
    files.push_back(r.out);
    std::printf("%s seed=%lld\n", microsim::FormatMetricsLine(r.controller, m).c_str(),
                static_cast<long long>(r.seed));
    PrintTiming(r.controller, r.seed, m, k, w);
  }
  microsim::WriteSummaryH5(out_path, rows, files, config_toml);
  std::printf("all_runs wall_s=%.2f runs=%zu parallel=%d\n", wall, all.size(), par);
  if (!quiet)
    std::printf("\n%s",
                microsim::FormatComparisonTable(rows, setup.sim.output.paper_table).c_str());
  std::fflush(stdout);  // the lines above first, when stdout and stderr share a file
  std::fprintf(stderr, "vsl microsim: wrote %s (summary) and %zu run files %s.*.h5\n",
               out_path.c_str(), files.size(), stem.c_str());
  return 0;
}

}  // namespace vsl::tools
