// `vsl train --config F [--set k=v]... | --resume RUN_DIR [--nproc N]`: trains an
// actor-critic policy (agents/trainer.h). With --resume the run directory's config.toml is the
// config. Distributed: --nproc N starts N local ranks (agents/distributed.h); under torchrun,
// srun or mpirun every process is a rank and reads its place from the environment.
// Exit codes (DESIGN.md section 4): 0 done or stopped cleanly by SIGINT/SIGTERM (checkpoint
// written), 2 bad input, 1 runtime failure (including a diverged run).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "agents/distributed.h"
#include "agents/trainer.h"
#include "envs/env_factory.h"
#include "envs/traffic_env.h"
#include "src/io/config.h"
#include "src/planner/frontier_predictor.h"
#include "src/util/input_error.h"
#include "tools/commands.h"

namespace vsl::tools {

int RunTrain(int argc, char** argv) {
  CLI::App app{"Train an actor-critic policy (A2C / PPO) on the traffic environment.", "vsl train"};
  std::string config_path, resume_dir;
  std::vector<std::string> sets;
  bool quiet = false;
  int nproc = 1;
  app.add_option("--config", config_path,
                 "TOML config: environment tables + [train], [agent], [output]");
  app.add_option("--set", sets, "override a config key, dotted.key=value (repeatable)")
      ->allow_extra_args(false);
  app.add_option(
      "--resume", resume_dir,
      "continue the run in RUN_DIR from its newest checkpoint (uses RUN_DIR/config.toml)");
  app.add_flag("--quiet", quiet, "no progress lines");
  app.add_option("--nproc", nproc,
                 "start N local ranks of a data-parallel run (under torchrun, srun or mpirun "
                 "the ranks come from the environment instead)")
      ->check(CLI::Range(1, 1024));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  const bool resume = !resume_dir.empty();
  if (resume && (!config_path.empty() || !sets.empty()))
    throw InputError("--resume takes the config from RUN_DIR/config.toml; drop --config/--set");
  if (!resume && config_path.empty())
    throw InputError("--config FILE (or --resume RUN_DIR) is required");
  if (resume) {
    config_path = (std::filesystem::path(resume_dir) / "config.toml").string();
    if (!std::filesystem::exists(config_path))
      throw InputError("--resume '" + resume_dir + "': no config.toml (not a run directory)");
  }
  const io::Config config = io::Config::LoadFile(config_path, sets);
  agents::TrainSetup setup = agents::TrainSetupFromConfig(config.root(), config.ToToml());
  if (resume) setup.output.run_dir = resume_dir;  // the directory may have been moved
  setup.progress = !quiet;
  setup.dist = agents::DistEnv::FromEnvironment();
  if (nproc > 1) {
    if (setup.dist.launcher != "single")
      throw InputError(
          "--nproc starts the ranks itself; drop it when a launcher (torchrun, srun, "
          "mpirun) sets the rank (" +
          setup.dist.launcher + ")");
    setup.train.Validate();  // a bad config fails once here, not once per rank
    std::vector<std::string> child{"vsl", "train"};
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--nproc") {
        ++i;
        continue;
      }
      if (a.rfind("--nproc=", 0) == 0) continue;
      child.push_back(a);
    }
    return agents::LaunchLocalRanks(nproc, child, setup.train.dist_timeout_s);
  }
  // observation.predictor: loaded here (LibTorch), never in envs/, as `vsl evaluate` does, so
  // that the policy trains on the forecast it is evaluated and deployed with. A missing or
  // bad file is exit 2 naming the key, before the run directory is made.
  envs::EnvConfig env_cfg = envs::ParseEnvConfig(config.root());
  if (env_cfg.observation.predictor != "none") {
    env_cfg.observation.predictor_impl =
        planner::LoadObservationPredictor(env_cfg.observation.predictor, config_path);
    std::fprintf(stderr, "vsl train: observation.predictor %s\n",
                 env_cfg.observation.predictor_impl->Describe().c_str());
  }
  // The real env is seeded through VecEnv::Reset(seed) (env i: seed + i).
  agents::VecEnvFactory make_env = [&env_cfg](int num_envs, uint64_t, int threads) {
    return std::make_unique<envs::TrafficVecEnv>(env_cfg, num_envs, threads);
  };
  agents::Trainer trainer(setup, make_env);
  config.IgnoreTables({"eval"});  // [eval] belongs to `vsl evaluate`
  config.CheckAllKeysUsed();      // every table has been read by now: reject unknown keys
  agents::InstallStopSignalHandlers();
  const agents::TrainOutcome out = trainer.Run(resume);
  if (trainer.rank() == 0)  // the ranks end alike; rank 0 speaks for them
    std::fprintf(out.status == agents::TrainStatus::kDiverged ? stderr : stdout, "vsl train: %s\n",
                 out.message.c_str());
  return out.exit_code();
}

}  // namespace vsl::tools
