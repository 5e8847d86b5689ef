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
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "src/closed_loop/microsim_experiment.h"
#include "src/closed_loop/process_pool.h"
#include "src/control/controller.h"
#include "src/planner/policy.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"
#include "tools/commands.h"

namespace vsl::tools {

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
  app.add_option("--policy", policy_path,
                 "TorchScript policy (vsl export) of --controller policy (default: the "
                 "config's [policy] path)");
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
      seeds_str.empty() ? std::vector<int64_t>{seed} : closed_loop::ParseSeeds(seeds_str);
  if (seed < 0 || seed > 2147483647) throw InputError("--seed must be in [0, 2^31)");

  const closed_loop::MicrosimExperiment experiment =
      closed_loop::LoadMicrosimExperiment(config_path, sets, no_figures);
  const std::vector<control::ControllerSpec> controllers = closed_loop::ExpandMicrosimControllers(
      controller_strs, experiment, sweep_points, config_path);
  const bool need_policy = std::any_of(controllers.begin(), controllers.end(),
                                       [](const auto& c) { return c.needs_policy(); });
  // The world's own policy ([policy] path) unless --policy names another.
  if (need_policy) policy_path = closed_loop::ResolveMicrosimPolicy(experiment, policy_path);
  if (!need_policy && !policy_path.empty())
    std::fprintf(stderr, "vsl microsim: --policy is not used without --controller policy\n");
  std::shared_ptr<control::BufferPolicy> learned;
  if (need_policy) {
    planner::TorchPolicy::SetThreads(1);
    learned = planner::TorchPolicy::Load(policy_path);
  }
  // Every controller's policy is checked against the corridor before anything runs.
  for (const auto& c : controllers) closed_loop::PolicyFor(experiment.setup, c, learned);
  util::CheckOutputPathWritable(out_path, "--out");

  if (controllers.size() == 1 && seeds.size() == 1) {  // one run: in this process
    closed_loop::RunOneMicrosim(experiment, controllers[0], learned, seeds[0], out_path, quiet,
                                stdout, stderr);
    return 0;
  }
  closed_loop::FanOutRequest request;
  request.self = closed_loop::SelfExecutable();
  request.config_path = config_path;
  request.sets = sets;
  request.policy_path = policy_path;
  request.no_figures = no_figures;
  request.jobs = jobs;
  closed_loop::RunMicrosimFanOut(experiment, controllers, seeds, request, out_path, quiet, stdout,
                                 stderr);
  return 0;
}

}  // namespace vsl::tools
