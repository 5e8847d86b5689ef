// `vsl tse`: the TSE prediction module (paper, "TSE Enhancement", "Prediction Module").
//
//   vsl tse dataset --config configs/tse.toml --days N --seed S --out D.h5
//       simulated mornings of the PDE model on the road of tse.env_config (src/tse/
//       day_simulator.h), windowed into the layout of src/tse/dataset.h;
//   vsl tse train --config configs/tse.toml --data D.h5 [--set k=v] | --resume RUN_DIR
//       trains the frontier Transformer (agents/tse/model.h, agents/tse/trainer.h);
//   vsl tse export --checkpoint RUN_DIR|C.pt --out predictor.pt
//       writes the TorchScript predictor (agents/tse/export.h: contract attributes);
//   vsl tse eval --data D.h5 [--predictor P.pt] [--config configs/tse.toml]
//       precision / recall / F1 of the frontier vector and speed MAE of the filled profile
//       on held-out days: persistence, constant velocity and the predictor.
// Exit codes: 0 ok, 2 bad input (file and field named), 1 runtime failure.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "agents/tse/export.h"
#include "agents/tse/trainer.h"
#include "envs/env_factory.h"
#include "envs/tse_days.h"
#include "src/io/config.h"
#include "src/planner/frontier_predictor.h"
#include "src/planner/policy.h"
#include "src/tse/dataset.h"
#include "src/tse/day_simulator.h"
#include "src/tse/evaluation.h"
#include "src/tse/tse_config.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

namespace fs = std::filesystem;

// Every [tse.*] table is read by every subcommand, so that an unknown key is an error
// whichever subcommand sees the file first.
struct TseConfig {
  std::string env_config;  // resolved path
  tse::DatasetOptions data;
  tse::FillOptions fill;
  agents::TseModelOptions model;
  agents::TseTrainOptions train;
  std::string run_dir;
  std::string text;  // effective TOML
};

TseConfig LoadTseConfig(const std::string& path, const std::vector<std::string>& sets) {
  io::Config cfg = io::Config::LoadFile(path, sets);
  TseConfig c;
  const std::optional<io::ConfigTable> tse = cfg.root().GetTable("tse");
  if (!tse) cfg.root().Fail("tse", "missing table [tse] (see configs/tse.toml)");
  const std::string env = tse->GetString("env_config", "default.toml");
  c.env_config = fs::path(env).is_absolute() ? env : (fs::path(path).parent_path() / env).string();
  c.data = tse::ParseDatasetOptions(tse);
  // Like env_config, the policy path is relative to the TSE config's directory.
  if (!c.data.env_policy.empty() && !fs::path(c.data.env_policy).is_absolute())
    c.data.env_policy = (fs::path(path).parent_path() / c.data.env_policy).string();
  c.fill = tse::ParseFillOptions(tse);
  c.model = agents::TseModelOptions::FromConfig(tse);
  c.train = agents::TseTrainOptions::FromConfig(tse);
  c.run_dir = "checkpoints/runs/tse";
  if (auto o = tse->GetTable("output")) c.run_dir = o->GetString("run_dir", c.run_dir);
  cfg.CheckAllKeysUsed();
  c.text = cfg.ToToml();
  return c;
}

int Dataset(const std::string& config_path, const std::vector<std::string>& sets,
            const std::vector<std::string>& env_sets, int days, uint64_t seed,
            const std::string& out) {
  const TseConfig tc = LoadTseConfig(config_path, sets);
  io::Config env_cfg = io::Config::LoadFile(tc.env_config, env_sets);
  const envs::EnvConfig env = envs::ParseEnvConfig(env_cfg.root());
  env_cfg.IgnoreTables(envs::kNonEnvTables);
  env_cfg.CheckAllKeysUsed();
  if (std::abs(tc.data.step_s - env.control.interval_s) > 1e-9)
    throw InputError(config_path + ": key 'tse.data.step_s': " + FormatValue(tc.data.step_s) +
                     " must equal control.interval_s = " + FormatValue(env.control.interval_s) +
                     " of " + tc.env_config + " (the environment measures once per interval)");
  util::CheckOutputPathWritable(out, "--out");
  tse::DayBase base;
  base.road = env.road;
  base.bottleneck_zone = env.BottleneckZone();
  base.demand.times_s = env.demand.times_s;
  base.demand.inflow_veh_per_s = env.demand.inflow_veh_per_s;
  base.demand.constant_veh_per_s = env.demand.constant_veh_per_s;
  base.duration_s = env.episode.duration_s;
  base.substep_s = env.control.substep_s;
  base.segment_length_m = env.observation.segment_length_m;
  base.space_mean = env.observation.segment_speed == envs::SegmentSpeed::kSpaceMean;
  base.day_start_s = env.observation.day_start_s;
  base.frontier = env.pipeline.bottleneck;
  const auto t0 = std::chrono::steady_clock::now();
  const std::string text =
      "# " + config_path + "\n" + tc.text + "\n# " + tc.env_config + "\n" + env_cfg.ToToml();
  // Environment days: the controller is a constant rho_b per day or the exported policy.
  std::unique_ptr<planner::TorchPolicy> policy;
  if (tc.data.env_days_fraction > 0.0 && tc.data.env_controller == "policy") {
    planner::TorchPolicy::SetThreads(1);
    policy = planner::TorchPolicy::Load(tc.data.env_policy);
    const auto& pos = policy->obs_positions_m();
    const auto& want = env.observation.offsets_m;
    bool same = pos.size() == want.size();
    for (size_t i = 0; same && i < pos.size(); ++i) same = std::abs(pos[i] - want[i]) < 1e-6;
    if (!same)
      throw InputError(config_path + ": key 'tse.data.env_policy': " + tc.data.env_policy +
                       ": observation offsets do not match observation.offsets_m of " +
                       tc.env_config);
  }
  std::vector<double> buf;
  envs::Controller ctl = [&](const std::vector<float>& obs, int n, int, std::vector<float>* a) {
    buf.resize(n);
    policy->Query(obs.data(), static_cast<size_t>(n), buf.data());
    a->resize(n);
    for (int i = 0; i < n; ++i) (*a)[i] = static_cast<float>(buf[i]);
  };
  // SplitMix64-style offset: the environment days' seeds never coincide with the PDE days'.
  const uint64_t env_seed = seed * 0x9E3779B97F4A7C15ull + 0xBF58476D1CE4E5B9ull;
  const tse::EnvDaysFn env_days = [&](const std::vector<int32_t>& ids) {
    return envs::SimulateEnvDays(env, ids, env_seed, 0, policy ? &ctl : nullptr);
  };
  const tse::TseDataset ds = tse::GenerateDataset(base, tc.data, seed, days, text, env_days);
  tse::WriteTseDataset(out, ds);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int64_t pos = 0;
  for (uint8_t f : ds.frontier) pos += f;
  std::printf(
      "vsl tse dataset: wrote %s: %d days, %zu samples, %zu segments, %lld frontier "
      "labels (%.2f per sample), %.1f s\n",
      out.c_str(), days, ds.samples(), ds.segments(), static_cast<long long>(pos),
      ds.samples() ? static_cast<double>(pos) / ds.samples() : 0.0, s);
  return 0;
}

int Eval(const std::string& data, const std::string& predictor, const std::string& config_path,
         const std::vector<std::string>& sets) {
  tse::FillOptions fill;
  if (!config_path.empty()) fill = LoadTseConfig(config_path, sets).fill;
  const tse::TseDataset ds = tse::ReadTseDataset(data);
  std::shared_ptr<planner::TorchFrontierModel> model;
  if (!predictor.empty()) model = planner::TorchFrontierModel::Load(predictor);
  // Without a config, the predictor is scored with the fill options it carries.
  if (model && config_path.empty()) fill = model->fill();
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<tse::MethodScore> scores = tse::EvaluatePredictors(ds, model.get(), fill);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("# %s: %zu samples, %zu segments, horizon %g s\n", data.c_str(), ds.samples(),
              ds.segments(), ds.horizon_s);
  for (const auto& sc : scores) std::printf("%s\n", tse::FormatMethodScore(sc).c_str());
  if (model)
    std::printf("# predictor vs persistence: f1 %+.4f, speed MAE %+.4f m/s (%.1f s)\n",
                scores.back().all.f1() - scores[0].all.f1(),
                scores.back().speed_mae_mps - scores[0].speed_mae_mps, s);
  return 0;
}

}  // namespace

int RunTse(int argc, char** argv) {
  CLI::App app{
      "TSE prediction: forecast the congestion frontiers horizon_s ahead (dataset, "
      "train, export, eval)",
      "vsl tse"};
  app.require_subcommand(1);
  std::string config_path, out, data, resume, checkpoint, predictor;
  std::vector<std::string> sets, env_sets;
  int days = 0;
  uint64_t seed = 1;
  bool quiet = false;

  CLI::App* ds = app.add_subcommand("dataset", "simulated mornings -> TSE dataset (HDF5)");
  ds->add_option("--config", config_path, "TSE config (TOML, configs/tse.toml)")->required();
  ds->add_option("--set", sets, "dotted.key=value override of the TSE config");
  ds->add_option("--env-set", env_sets, "dotted.key=value override of tse.env_config");
  ds->add_option("--days", days, "simulated mornings")->required()->check(CLI::Range(1, 100000));
  ds->add_option("--seed", seed, "day k uses seed + k");
  ds->add_option("--out", out, "output HDF5 file")->required();

  CLI::App* tr = app.add_subcommand("train", "train the frontier Transformer");
  tr->add_option("--config", config_path, "TSE config (TOML)");
  tr->add_option("--set", sets, "dotted.key=value override");
  tr->add_option("--data", data, "training dataset (vsl tse dataset)")->required();
  tr->add_option("--resume", resume, "continue the run in RUN_DIR (its config.toml)");
  tr->add_flag("--quiet", quiet, "no progress lines");

  CLI::App* ex = app.add_subcommand("export", "write the TorchScript predictor");
  ex->add_option("--checkpoint", checkpoint, "run directory (best.pt) or checkpoint file")
      ->required();
  ex->add_option("--out", out, "output .pt")->required();

  CLI::App* ev = app.add_subcommand("eval", "frontier F1 and speed MAE vs the baselines");
  ev->add_option("--data", data, "held-out dataset")->required();
  ev->add_option("--predictor", predictor, "exported predictor (.pt); without: baselines only");
  ev->add_option("--config", config_path, "TSE config ([tse.fill]); default: built-in");
  ev->add_option("--set", sets, "dotted.key=value override");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (ds->parsed()) return Dataset(config_path, sets, env_sets, days, seed, out);
  if (ev->parsed()) return Eval(data, predictor, config_path, sets);
  if (tr->parsed()) {
    const bool is_resume = !resume.empty();
    if (is_resume && (!config_path.empty() || !sets.empty()))
      throw InputError("--resume takes the config from RUN_DIR/config.toml; drop --config/--set");
    if (!is_resume && config_path.empty())
      throw InputError("--config FILE (or --resume RUN_DIR) is required");
    if (is_resume) {
      config_path = (fs::path(resume) / "config.toml").string();
      if (!fs::exists(config_path))
        throw InputError("--resume '" + resume + "': no config.toml (not a run directory)");
    }
    TseConfig tc = LoadTseConfig(config_path, sets);
    agents::TseTrainSetup setup;
    setup.model = tc.model;
    setup.train = tc.train;
    setup.fill = tc.fill;
    setup.run_dir = is_resume ? resume : tc.run_dir;
    setup.config_text = tc.text;
    setup.progress = !quiet;
    const tse::TseDataset d = tse::ReadTseDataset(data);
    agents::InstallStopSignalHandlers();
    agents::TseTrainer trainer(setup, d);
    const agents::TseTrainOutcome r = trainer.Run(is_resume);
    std::printf("vsl tse train: %s\n", r.message.c_str());
    return r.exit_code;
  }
  if (ex->parsed()) {
    util::CheckOutputPathWritable(out, "--out");
    agents::ExportTsePredictor(agents::ResolveTseCheckpoint(checkpoint), out, "vsl tse export");
    std::printf("vsl tse export: wrote %s\n", out.c_str());
    return 0;
  }
  return 2;
}

}  // namespace vsl::tools
