// `vsl bench simulator|env|planner|train`: throughput figures. Machine-readable key=value
// lines (cell_updates_per_s=, env_steps_per_s=, plan_update_ms=; with `planner --controller
// mpc` also mpc_solve_ms_per_update= and the other mpc_* figures; `train`: profile_*= and
// train_steps_per_s=) plus one human line each.
#include <stdlib.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "agents/trainer.h"
#include "envs/env_bench.h"
#include "envs/env_factory.h"
#include "src/control/controller.h"
#include "src/io/config.h"
#include "src/model/bench_simulator.h"
#include "src/planner/planner_bench.h"
#include "src/util/blas.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

// `vsl bench train`: `updates` updates of the config's training in a scratch run directory
// (removed afterwards), then the trainer's profile (agents/trainer.h TrainProfile).
int BenchTrain(const std::string& config_path, const std::vector<std::string>& sets,
               int64_t updates, unsigned hw) {
  io::Config config = io::Config::LoadFile(config_path, sets);
  agents::TrainSetup setup = agents::TrainSetupFromConfig(config.root(), config.ToToml());
  std::string dir = (std::filesystem::temp_directory_path() / "vsl_bench_train_XXXXXX").string();
  if (::mkdtemp(dir.data()) == nullptr) throw std::runtime_error("cannot create " + dir);
  setup.output.run_dir = dir + "/run";
  setup.progress = false;
  setup.train.total_steps = updates * setup.train.batch_size();
  agents::VecEnvFactory make_env = [&config](int num_envs, uint64_t, int threads) {
    return envs::MakeVecEnv(config.root(), num_envs, threads);
  };
  agents::TrainOutcome out;
  try {
    agents::Trainer trainer(setup, make_env);
    config.IgnoreTables({"eval"});
    config.CheckAllKeysUsed();
    out = trainer.Run(false);
  } catch (...) {
    std::filesystem::remove_all(dir);
    throw;
  }
  std::filesystem::remove_all(dir);
  std::printf("%s", out.profile.Format().c_str());
  // The learner's rate depends on the BLAS and its kernel (src/util/blas.h): say which.
  const BlasInfo blas = QueryBlas();
  std::printf("blas_sgemm_library=%s\nblas_coretype=%s\n", blas.sgemm_library.c_str(),
              blas.coretype.c_str());
  if (const std::string why = BlasMismatch(blas); !why.empty())
    std::printf("# blas: not the owned BLAS: %s\n", why.c_str());
  std::printf("train_steps_per_s=%.6g\n",
              out.profile.wall_s > 0.0 ? static_cast<double>(out.steps) / out.profile.wall_s : 0.0);
  std::printf(
      "# train: %s, %lld updates of %lld steps (%d envs, train.threads = %d), %u hw "
      "threads: %.2f s, %.3g env steps/s\n",
      config_path.c_str(), static_cast<long long>(out.updates),
      static_cast<long long>(setup.train.batch_size()), setup.train.num_envs, setup.train.threads,
      hw, out.profile.wall_s,
      out.profile.wall_s > 0.0 ? static_cast<double>(out.steps) / out.profile.wall_s : 0.0);
  return out.exit_code();
}

}  // namespace

int RunBench(int argc, char** argv) {
  CLI::App app{"Throughput benchmarks (report ratios and rates, with the machine context)",
               "vsl bench"};
  app.require_subcommand(1);

  model::SimBenchOptions sim;
  auto* s = app.add_subcommand("simulator", "PDE-ODE road batch vs a bare Godunov loop");
  s->add_option("--envs", sim.envs, "roads in the batch")->check(CLI::PositiveNumber);
  s->add_option("--cells", sim.cells, "cells per road")->check(CLI::Range(2, 1 << 24));
  s->add_option("--avs", sim.avs, "AVs per road")->check(CLI::NonNegativeNumber);
  s->add_option("--seconds", sim.seconds, "simulated seconds per road")->check(CLI::PositiveNumber);
  s->add_option("--threads", sim.threads, "0 = all cores")->check(CLI::NonNegativeNumber);
  s->add_option("--isa", sim.isa,
                "instruction-set path of the batch: baseline, avx2, avx512 (native in a "
                "-DVSL_NATIVE=ON build); default: $VSL_ISA, else the best this CPU runs");

  std::string env_config;
  int env_envs = 64, env_threads = 0;
  double env_seconds = 5.0;
  std::vector<std::string> env_sets;
  auto* e = app.add_subcommand("env", "vectorized environment steps per second");
  e->add_option("--config", env_config, "environment config (TOML)")->required();
  e->add_option("--envs", env_envs, "number of envs")->check(CLI::PositiveNumber);
  e->add_option("--seconds", env_seconds, "wall-clock seconds to run")->check(CLI::PositiveNumber);
  e->add_option("--threads", env_threads, "0 = all cores")->check(CLI::NonNegativeNumber);
  e->add_option("--set", env_sets, "dotted.key=value override");

  std::string plan_config = "configs/planner.toml";
  std::string plan_controller = "policy";
  double plan_seconds = 2.0;
  auto* p = app.add_subcommand("planner", "one plan update (15 km, 3 lanes, fusion)");
  p->add_option("--config", plan_config, "planner config (TOML)");
  p->add_option("--controller", plan_controller,
                "policy (synthetic policy + buffer design) or mpc (ETA + QP, Ipopt)")
      ->check(CLI::IsMember({"policy", "mpc"}));
  p->add_option("--seconds", plan_seconds, "wall-clock seconds to run")->check(CLI::PositiveNumber);

  std::string train_config;
  int64_t train_updates = 20;
  std::vector<std::string> train_sets;
  auto* tr = app.add_subcommand(
      "train",
      "where the time of training goes: env, policy, buffer, GAE, update, eval, checkpoints");
  tr->add_option("--config", train_config, "training config (TOML), e.g. configs/default.toml")
      ->required();
  tr->add_option("--updates", train_updates, "updates to run")->check(CLI::PositiveNumber);
  tr->add_option("--set", train_sets, "dotted.key=value override");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }
  const unsigned hw = std::thread::hardware_concurrency();
  if (tr->parsed()) return BenchTrain(train_config, train_sets, train_updates, hw);
  if (s->parsed()) {
    std::printf("%s", model::FormatSimBench(sim, model::BenchSimulator(sim), hw).c_str());
    return 0;
  }
  if (e->parsed()) {
    io::Config cfg = io::Config::LoadFile(env_config, env_sets);
    const envs::EnvBenchResult r = envs::BenchEnv(cfg.root(), env_envs, env_seconds, env_threads);
    std::printf("env_steps_per_s=%.6g\n", r.env_steps_per_s);
    std::printf("bare_env_steps_per_s=%.6g\n", r.bare_env_steps_per_s);
    std::printf("env_to_bare=%.4g\n", r.env_steps_per_s / r.bare_env_steps_per_s);
    std::printf(
        "# env: %s, %d envs, %u hw threads, threads=%d: %.3g env steps/s; the bare solver (%d "
        "steps x %d cells per env step, %s path) %.3g, ratio %.3f\n",
        env_config.c_str(), env_envs, hw, env_threads, r.env_steps_per_s,
        r.solver_steps_per_env_step, r.cells, r.bare_isa.c_str(), r.bare_env_steps_per_s,
        r.env_steps_per_s / r.bare_env_steps_per_s);
    return 0;
  }
  if (p->parsed()) {
    const control::TargetMode mode =
        control::ParseController(plan_controller, "--controller").target_mode();
    const planner::PlannerBenchResult r = planner::RunPlannerBench(plan_config, plan_seconds, mode);
    std::printf("%s", planner::FormatPlannerBench(plan_config, mode, r).c_str());
    return 0;
  }
  return 2;
}

}  // namespace vsl::tools
