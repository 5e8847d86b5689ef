// `vsl evaluate`: headless evaluation of a learned policy (--checkpoint or --policy) and of
// the baselines (none | constant:<rho_b> | constant:off | sweep | mpc) on an environment
// config (constant:off needs [action] off_band_veh_per_m > 0). Prints one
// machine-readable line per controller, writes E.h5 (per-episode fields + summary table)
// and PNG figures: time-space heatmaps of speed and target speed per controller, and the
// learning curve of the run directory when one is known.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "agents/export.h"
#include "envs/env_factory.h"
#include "envs/evaluation.h"
#include "src/control/controller.h"
#include "src/io/atomic_file.h"
#include "src/io/config.h"
#include "src/io/csv.h"
#include "src/io/plot.h"
#include "src/model/input_error.h"
#include "src/planner/frontier_predictor.h"
#include "src/planner/policy.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

namespace fs = std::filesystem;

// The controller's name in file names ("constant:0.12" -> "constant_0.12").
std::string Slug(const std::string& name) { return control::ControllerSpec{{}, 0.0, name}.tag(); }

// Transposes (frames, cells) into PLplot's (x = time, y = space) layout.
void Heatmap(const std::string& path, const std::string& title, const envs::EpisodeFields& e,
             const std::vector<double>& field, double vmax, bool with_avs) {
  const int frames = e.frames(), cells = e.cells();
  if (frames < 2 || cells < 1) return;
  std::vector<double> v(static_cast<size_t>(frames) * cells);
  for (int k = 0; k < frames; ++k)
    for (int j = 0; j < cells; ++j) v[static_cast<size_t>(k) * cells + j] = field[k * cells + j];
  io::HeatmapOptions opt;
  opt.title = title;
  opt.value_max = vmax;
  std::vector<std::vector<double>> ox, oy;
  if (with_avs) {
    // At most ~20 trajectories: more hide the field underneath.
    const size_t avs = e.av_ids.size();
    const size_t stride = std::max<size_t>(1, (avs + 19) / 20);
    for (size_t a = 0; a < avs; a += stride) {
      std::vector<double> xs(frames), ys(frames);
      for (int k = 0; k < frames; ++k) {
        xs[k] = e.t_s[k] / 60.0;
        ys[k] = e.av_position[k * avs + a] / 1000.0;
      }
      ox.push_back(std::move(xs));
      oy.push_back(std::move(ys));
    }
  }
  const double dx = cells > 1 ? e.x_m[1] - e.x_m[0] : 1.0;
  opt.y_label = "position (km)";
  io::WriteHeatmapPng(path, opt, v, frames, cells, e.t_s.front() / 60.0, e.t_s.back() / 60.0,
                      (e.x_m.front() - 0.5 * dx) / 1000.0, (e.x_m.back() + 0.5 * dx) / 1000.0, ox,
                      oy);
}

// metrics.csv of a run directory -> learning curve (recent return and eval return).
bool LearningCurve(const std::string& run_dir, const std::string& out_png) {
  const fs::path metrics = fs::path(run_dir) / "metrics.csv";
  if (!fs::exists(metrics)) return false;
  std::ifstream in(metrics);
  std::string header;
  if (!std::getline(in, header)) return false;
  std::vector<std::string> cols;
  {
    std::stringstream ss(header);
    std::string c;
    while (std::getline(ss, c, ',')) cols.push_back(c);
  }
  auto col = [&](const std::string& name) {
    return static_cast<int>(std::find(cols.begin(), cols.end(), name) - cols.begin());
  };
  const int c_steps = col("steps"), c_ret = col("mean_return");
  io::LineSeries ret{"mean episode return (training)", {}, {}};
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) f.push_back(c);
    auto get = [&](int i) {
      return i < static_cast<int>(f.size()) ? std::strtod(f[i].c_str(), nullptr) : NAN;
    };
    const double steps = get(c_steps);
    if (c_ret < static_cast<int>(cols.size())) {
      ret.x.push_back(steps);
      ret.y.push_back(get(c_ret));
    }
  }
  std::vector<io::LineSeries> series;
  if (!ret.x.empty()) series.push_back(ret);
  // Evaluation returns, if the trainer wrote them.
  const fs::path eval = fs::path(run_dir) / "eval.csv";
  if (fs::exists(eval)) {
    std::ifstream ein(eval);
    std::string h;
    std::getline(ein, h);
    std::vector<std::string> ec;
    std::stringstream hs(h);
    std::string c;
    while (std::getline(hs, c, ',')) ec.push_back(c);
    const int es = static_cast<int>(std::find(ec.begin(), ec.end(), "steps") - ec.begin());
    int er = static_cast<int>(std::find(ec.begin(), ec.end(), "mean_return") - ec.begin());
    if (er == static_cast<int>(ec.size()))
      er = static_cast<int>(std::find(ec.begin(), ec.end(), "eval_return") - ec.begin());
    io::LineSeries evs{"mean episode return (deterministic evaluation)", {}, {}};
    while (std::getline(ein, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      while (std::getline(ss, c, ',')) f.push_back(c);
      if (es < static_cast<int>(f.size()) && er < static_cast<int>(f.size())) {
        evs.x.push_back(std::strtod(f[es].c_str(), nullptr));
        evs.y.push_back(std::strtod(f[er].c_str(), nullptr));
      }
    }
    if (!evs.x.empty()) series.push_back(evs);
  }
  if (series.empty()) return false;
  io::LinePlotOptions opt;
  opt.title = "learning curve: " + run_dir;
  opt.x_label = "environment steps";
  opt.y_label = "episode return";
  io::WriteLinePlotPng(out_png, opt, series);
  return true;
}

}  // namespace

int RunEvaluate(int argc, char** argv) {
  CLI::App app{"Evaluate a policy and baselines headless on an environment config", "vsl evaluate"};
  std::string config_path, checkpoint, policy_path, out, figures_dir, run_dir;
  std::vector<std::string> sets, baselines;
  int episodes = 4, threads = 0, sweep_points = 0;
  uint64_t seed = 12345;
  bool no_figures = false;
  app.add_option("--config", config_path, "environment config (TOML)")->required();
  app.add_option("--set", sets, "dotted.key=value override");
  auto* ck = app.add_option("--checkpoint", checkpoint, "training checkpoint (.pt) or run dir");
  auto* po = app.add_option("--policy", policy_path, "exported TorchScript policy (.pt)");
  ck->excludes(po);
  app.add_option("--baseline", baselines,
                 "none | constant:<rho_b> | constant:off | sweep | mpc (repeatable; default with a "
                 "policy: none, sweep; without: none)");
  app.add_option("--episodes", episodes, "episodes per controller")->check(CLI::Range(1, 4096));
  app.add_option("--seed", seed, "episode k uses seed + k (same for every controller)");
  app.add_option("--threads", threads, "0 = all cores")->check(CLI::NonNegativeNumber);
  app.add_option("--sweep-points", sweep_points,
                 "constants in a sweep (default eval.sweep_points)");
  app.add_option("--out", out, "output HDF5 file")->required();
  app.add_option("--figures", figures_dir, "directory for PNG figures (default: next to --out)");
  app.add_option("--run-dir", run_dir, "training run directory for the learning curve");
  app.add_flag("--no-figures", no_figures, "skip the PNG figures");
  std::optional<uint64_t> train_seed;
  int train_episodes = 0;
  std::string summary_csv;
  app.add_option("--train-seed", train_seed,
                 "with sweep: also pick the constant on the training seeds train_seed + k "
                 "(default train.seed of the config, else 1) and score the pick held out");
  app.add_option("--train-episodes", train_episodes,
                 "episodes of that pick (default --episodes; 0 with --train-seed unset: as "
                 "--episodes)")
      ->check(CLI::Range(0, 4096));
  app.add_option("--summary-csv", summary_csv,
                 "the summary table (relative throughputs, both constant picks) as CSV");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }

  io::Config cfg = io::Config::LoadFile(config_path, sets);
  envs::EnvConfig env_cfg = envs::ParseEnvConfig(cfg.root());
  // observation.predictor: the TSE predictor is loaded here (LibTorch), never in envs/.
  if (env_cfg.observation.predictor != "none") {
    env_cfg.observation.predictor_impl =
        planner::LoadObservationPredictor(env_cfg.observation.predictor, config_path);
    std::fprintf(stderr, "vsl evaluate: observation.predictor %s\n",
                 env_cfg.observation.predictor_impl->Describe().c_str());
  }
  int cfg_sweep = 7;
  if (auto ev = cfg.root().GetTable("eval")) {
    cfg_sweep = static_cast<int>(ev->GetInt("sweep_points", cfg_sweep));
    if (cfg_sweep < 2) ev->Fail("sweep_points", "must be >= 2");
  }
  if (sweep_points == 0) sweep_points = cfg_sweep;
  if (sweep_points < 2) throw InputError("--sweep-points: must be >= 2");
  // The trainer's envs are seeded train.seed + k: the fair constant is picked there.
  if (!train_seed) {
    train_seed = 1;
    if (auto tr = cfg.root().GetTable("train"))
      if (tr->Has("seed")) train_seed = static_cast<uint64_t>(tr->GetInt("seed"));
  }
  if (train_episodes == 0) train_episodes = episodes;
  cfg.IgnoreTables({"train", "agent", "output"});
  cfg.CheckAllKeysUsed();

  // Controllers (the registry, src/control/controller.h): baselines first, then the policy.
  const bool have_policy = !checkpoint.empty() || !policy_path.empty();
  if (baselines.empty())
    baselines =
        have_policy ? std::vector<std::string>{"none", "sweep"} : std::vector<std::string>{"none"};
  std::vector<control::ControllerSpec> specs;
  for (const control::ControllerSpec& c : control::ParseControllers(baselines, "--baseline")) {
    if (c.needs_policy())
      throw InputError("--baseline policy: the policy is given by --policy or --checkpoint");
    // The env clips actions to the bounds; a constant outside them would run as the bound
    // while its results carry the requested value, so it is refused instead.
    control::CheckConstantInBounds(
        c, env_cfg.action.rho_b_min_veh_per_m, env_cfg.action.rho_b_max_veh_per_m,
        "action.rho_b_min_veh_per_m / action.rho_b_max_veh_per_m of " + config_path);
    envs::ExpandController(c, env_cfg, sweep_points);  // constant:off needs the "off" band
    specs.push_back(c);
  }

  std::unique_ptr<planner::TorchPolicy> policy;
  std::string policy_source;
  if (!checkpoint.empty()) {
    // Evaluate exactly what would be deployed: export to TorchScript, load it back.
    const std::string ckpt = agents::ResolveCheckpointPath(checkpoint);
    if (run_dir.empty()) run_dir = fs::path(ckpt).parent_path().string();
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
    policy_source = ckpt;
  } else if (!policy_path.empty()) {
    policy = planner::TorchPolicy::Load(policy_path);
    policy_source = policy_path;
  }
  if (policy) {
    planner::TorchPolicy::SetThreads(1);
    envs::CheckObservationOffsets(policy->obs_positions_m(), env_cfg, policy_source, config_path);
    envs::CheckObservationLayout(*policy, env_cfg, policy_source, config_path);
  }

  io::CheckOutputPathWritable(out, "--out");
  if (!summary_csv.empty()) io::CheckOutputPathWritable(summary_csv, "--summary-csv");
  std::vector<envs::EvalResult> results, train_sweep;
  for (const auto& spec : specs) {
    if (spec.kind == control::ControllerKind::kSweep)
      train_sweep = envs::RunBaseline(env_cfg, spec, sweep_points, train_episodes, *train_seed,
                                      threads, false);
    auto rs = envs::RunBaseline(env_cfg, spec, sweep_points, episodes, seed, threads, true);
    for (auto& r : rs) {
      std::printf("%s\n", envs::FormatEvalLine(r).c_str());
      std::fflush(stdout);
      results.push_back(std::move(r));
    }
  }
  if (policy) {
    const envs::Controller ctl = envs::PolicyController(policy.get());
    auto r = envs::RunEpisodes(env_cfg, "policy", &ctl, episodes, seed, threads, true);
    std::printf("%s\n", envs::FormatEvalLine(r).c_str());
    results.push_back(std::move(r));
  }

  // Summary vs `none`, the best constant (in-sample) and the training-seed pick.
  const envs::EvaluationSummary summary =
      envs::SummarizeEvaluation(results, train_sweep, *train_seed, train_episodes);
  for (const std::string& line : envs::FormatSummaryLines(summary))
    std::printf("%s\n", line.c_str());
  if (!summary_csv.empty())
    io::WriteFileAtomic(summary_csv, envs::FormatSummaryCsv(results, train_sweep, summary));

  envs::WriteEvaluationH5(out, results, cfg.ToToml(), policy_source);

  if (!no_figures) {
    fs::path dir = figures_dir.empty() ? fs::path(out).parent_path() : fs::path(figures_dir);
    if (dir.empty()) dir = ".";
    fs::create_directories(dir);
    const std::string stem = fs::path(out).stem().string();
    int written = 0;
    for (const auto& r : results) {
      if (r.fields.empty()) continue;
      const auto& e = r.fields.front();
      const std::string base = (dir / (stem + "_" + Slug(r.controller))).string();
      const double vmax = env_cfg.road.speed_limit_mps;
      Heatmap(base + "_speed.png", "speed, " + r.controller + " (episode 0; AVs in black)", e,
              e.speed, vmax, true);
      bool any_target = false;
      for (double v : e.target_speed) any_target = any_target || std::isfinite(v);
      if (any_target) {
        std::vector<double> tgt = e.target_speed;
        for (double& v : tgt)
          if (!std::isfinite(v)) v = vmax;  // no target: shown as the speed limit
        Heatmap(base + "_target_speed.png", "target speed, " + r.controller + " (episode 0)", e,
                tgt, vmax, false);
        ++written;
      }
      ++written;
    }
    if (!run_dir.empty() && LearningCurve(run_dir, (dir / (stem + "_learning_curve.png")).string()))
      ++written;
    std::printf("# wrote %s and %d figures in %s\n", out.c_str(), written, dir.string().c_str());
  }
  return 0;
}

}  // namespace vsl::tools
