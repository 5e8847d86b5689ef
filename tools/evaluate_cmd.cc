// `vsl evaluate`: headless evaluation of a learned policy (--checkpoint or --policy) and of
// the baselines (none | constant:<rho_b> | constant:off | sweep | mpc) on an environment
// config (constant:off needs [action] off_band_veh_per_m > 0). Prints one
// machine-readable line per controller, writes E.h5 (per-episode fields + summary table)
// and PNG figures: time-space heatmaps of speed and target speed per controller, and the
// learning curve of the run directory when one is known.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "agents/export.h"
#include "envs/env_factory.h"
#include "envs/evaluation.h"
#include "envs/evaluation_report.h"
#include "src/control/controller.h"
#include "src/io/config.h"
#include "src/planner/frontier_predictor.h"
#include "src/planner/policy.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

namespace fs = std::filesystem;

// The policy of --checkpoint (exported to TorchScript and loaded back: exactly what would be
// deployed; run_dir defaults to the checkpoint's directory) or of --policy; null with neither.
std::unique_ptr<planner::TorchPolicy> LoadEvalPolicy(const std::string& checkpoint,
                                                     const std::string& policy_path,
                                                     std::string* run_dir, std::string* source) {
  std::unique_ptr<planner::TorchPolicy> policy;
  if (!checkpoint.empty()) {
    const std::string ckpt = agents::ResolveCheckpointPath(checkpoint);
    if (run_dir->empty()) *run_dir = fs::path(ckpt).parent_path().string();
    const std::string tmp =
        (fs::temp_directory_path() / ("vsl_eval_policy_" + std::to_string(::getpid()) + ".pt"))
            .string();
    agents::TorchScriptExporter().Export(agents::LoadExportInput(ckpt, "vsl evaluate"), tmp);
    try {
      policy = planner::TorchPolicy::Load(tmp);
    } catch (...) {
      std::remove(tmp.c_str());
      throw;
    }
    std::remove(tmp.c_str());
    *source = ckpt;
  } else if (!policy_path.empty()) {
    policy = planner::TorchPolicy::Load(policy_path);
    *source = policy_path;
  }
  return policy;
}

// The command line of `vsl evaluate` (the header comment).
struct EvaluateArgs {
  std::string config_path, checkpoint, policy_path, out, figures_dir, run_dir, summary_csv;
  std::vector<std::string> sets, baselines;
  int episodes = 4, threads = 0, sweep_points = 0, train_episodes = 0;
  uint64_t seed = 12345;
  std::optional<uint64_t> train_seed;
  bool no_figures = false;
};

void AddEvaluateOptions(CLI::App& app, EvaluateArgs& a) {
  app.add_option("--config", a.config_path, "environment config (TOML)")->required();
  app.add_option("--set", a.sets, "dotted.key=value override");
  auto* ck = app.add_option("--checkpoint", a.checkpoint, "training checkpoint (.pt) or run dir");
  auto* po = app.add_option("--policy", a.policy_path, "exported TorchScript policy (.pt)");
  ck->excludes(po);
  app.add_option("--baseline", a.baselines,
                 "none | constant:<rho_b> | constant:off | sweep | mpc (repeatable; default with a "
                 "policy: none, sweep; without: none)");
  app.add_option("--episodes", a.episodes, "episodes per controller")->check(CLI::Range(1, 4096));
  app.add_option("--seed", a.seed, "episode k uses seed + k (same for every controller)");
  app.add_option("--threads", a.threads, "0 = all cores")->check(CLI::NonNegativeNumber);
  app.add_option("--sweep-points", a.sweep_points,
                 "constants in a sweep (default eval.sweep_points)");
  app.add_option("--out", a.out, "output HDF5 file")->required();
  app.add_option("--figures", a.figures_dir, "directory for PNG figures (default: next to --out)");
  app.add_option("--run-dir", a.run_dir, "training run directory for the learning curve");
  app.add_flag("--no-figures", a.no_figures, "skip the PNG figures");
  app.add_option("--train-seed", a.train_seed,
                 "with sweep: also pick the constant on the training seeds train_seed + k "
                 "(default train.seed of the config, else 1) and score the pick held out");
  app.add_option("--train-episodes", a.train_episodes,
                 "episodes of that pick (default --episodes; 0 with --train-seed unset: as "
                 "--episodes)")
      ->check(CLI::Range(0, 4096));
  app.add_option("--summary-csv", a.summary_csv,
                 "the summary table (relative throughputs, both constant picks) as CSV");
}

}  // namespace

int RunEvaluate(int argc, char** argv) {
  CLI::App app{"Evaluate a policy and baselines headless on an environment config", "vsl evaluate"};
  EvaluateArgs a;
  AddEvaluateOptions(app, a);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }

  io::Config cfg = io::Config::LoadFile(a.config_path, a.sets);
  envs::EnvConfig env_cfg = envs::ParseEnvConfig(cfg.root());
  // observation.predictor: the TSE predictor is loaded here (LibTorch), never in envs/.
  if (env_cfg.observation.predictor != "none") {
    env_cfg.observation.predictor_impl =
        planner::LoadObservationPredictor(env_cfg.observation.predictor, a.config_path);
    std::fprintf(stderr, "vsl evaluate: observation.predictor %s\n",
                 env_cfg.observation.predictor_impl->Describe().c_str());
  }
  a.sweep_points = envs::ReadSweepPoints(cfg, a.sweep_points);
  const uint64_t train_seed = envs::ReadTrainSeed(cfg, a.train_seed);
  const int train_episodes = a.train_episodes == 0 ? a.episodes : a.train_episodes;
  cfg.IgnoreTables({"train", "agent", "output"});
  cfg.CheckAllKeysUsed();
  // Controllers (the registry, src/control/controller.h): baselines first, then the policy.
  const std::vector<control::ControllerSpec> specs =
      envs::ParseEvalBaselines(a.baselines, !a.checkpoint.empty() || !a.policy_path.empty(),
                               env_cfg, a.sweep_points, a.config_path);
  std::string policy_source;
  const std::unique_ptr<planner::TorchPolicy> policy =
      LoadEvalPolicy(a.checkpoint, a.policy_path, &a.run_dir, &policy_source);
  if (policy) {
    planner::TorchPolicy::SetThreads(1);
    envs::CheckObservationOffsets(policy->obs_positions_m(), env_cfg, policy_source, a.config_path);
    envs::CheckObservationLayout(*policy, env_cfg, policy_source, a.config_path);
  }

  util::CheckOutputPathWritable(a.out, "--out");
  if (!a.summary_csv.empty()) util::CheckOutputPathWritable(a.summary_csv, "--summary-csv");
  std::vector<envs::EvalResult> results, train_sweep;
  for (const auto& spec : specs) {
    if (spec.kind == control::ControllerKind::kSweep)
      train_sweep = envs::RunBaseline(env_cfg, spec, a.sweep_points, train_episodes, train_seed,
                                      a.threads, false);
    auto rs = envs::RunBaseline(env_cfg, spec, a.sweep_points, a.episodes, a.seed, a.threads, true);
    for (auto& r : rs) {
      // A sweep's point that is also asked for by name (constant:off) is reported once.
      if (envs::FindResult(results, r.controller)) continue;
      std::printf("%s\n", envs::FormatEvalLine(r).c_str());
      std::fflush(stdout);
      results.push_back(std::move(r));
    }
  }
  if (policy) {
    const envs::Controller ctl = envs::PolicyController(policy.get());
    auto r = envs::RunEpisodes(env_cfg, "policy", &ctl, a.episodes, a.seed, a.threads, true);
    std::printf("%s\n", envs::FormatEvalLine(r).c_str());
    results.push_back(std::move(r));
  }
  // Summary vs `none`, the best constant (in-sample) and the training-seed pick.
  const envs::EvaluationSummary summary =
      envs::SummarizeEvaluation(results, train_sweep, train_seed, train_episodes);
  for (const std::string& line : envs::FormatSummaryLines(summary))
    std::printf("%s\n", line.c_str());
  if (!a.summary_csv.empty())
    util::WriteFileAtomic(a.summary_csv, envs::FormatSummaryCsv(results, train_sweep, summary));
  envs::WriteEvaluationH5(a.out, results, cfg.ToToml(), policy_source);
  if (!a.no_figures) {
    fs::path dir = a.figures_dir.empty() ? fs::path(a.out).parent_path() : fs::path(a.figures_dir);
    if (dir.empty()) dir = ".";
    const int written =
        envs::WriteEvaluationFigures(results, env_cfg.road.speed_limit_mps, dir.string(),
                                     fs::path(a.out).stem().string(), a.run_dir);
    std::printf("# wrote %s and %d figures in %s\n", a.out.c_str(), written, dir.string().c_str());
  }
  return 0;
}

}  // namespace vsl::tools
