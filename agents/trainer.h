// The training loop (DESIGN.md section 4, `vsl train`). No LibTorch in this header, so the
// command line that includes it stays a light translation unit.
//
// Run directory (output.run_dir):
//   config.toml   the effective config (file + --set overrides)
//   metrics.csv   one row per update: update, steps, episodes, mean_return (mean of the last
//                 kRecentEpisodes episode returns, nan before the first), mean_throughput_
//                 veh_per_h (mean over the rollout's env steps), policy_loss, value_loss,
//                 entropy, approx_kl, clip_fraction, grad_norm, lr, steps_per_s, wall_s
//   eval.csv      one row per evaluation: update, steps, episodes, mean_return, std_return,
//                 min_return, max_return, mean_throughput_veh_per_h
//   ckpt_<update>.pt  the last train.keep_checkpoints checkpoints (checkpoint.h), written
//                 every train.checkpoint_every_updates updates, at the end, and on a stop
//   best.pt       the checkpoint with the best mean evaluation return so far
//
// Evaluation: the deterministic policy (squashed mean) on separate eval envs, one episode per
// env, all reset with the same seed (train.seed + kEvalSeedOffset) so evaluations compare the
// same scenarios; it reads the policy only and never touches the training RNGs or env.
//
// Exact resume: the checkpoint holds the weights, Adam state, normalizer, both torch RNG
// states, the env state bytes, the current observations, the episode statistics and the
// counters, so Run(resume = true) continues exactly where the checkpoint left off; rows of
// metrics.csv / eval.csv written after that checkpoint are dropped on resume.
//
// Stop (SIGINT/SIGTERM via InstallStopSignalHandlers): the loop checks the flag between
// updates, writes a checkpoint and returns kInterrupted. A second signal kills the process.
// Divergence: a non-finite loss, gradient or parameter stops the run with kDiverged; no
// checkpoint is written after the last good one.
//
// Distributed (data parallel, DD-PPO style; TrainSetup::dist, agents/distributed.h): W ranks
// of E = train.num_envs envs each train one policy on the G = W * E envs. Rank r's env i is
// global env r * E + i, seeded train.seed + r * E + i. After every env step the ranks share
// every env's observation, reward and episode end (one all-gather), so the observation
// normalizer, the episode statistics and the metrics are those of all G envs; the action noise
// of all G envs and the minibatch permutations come from one generator that is the same on
// every rank; every gradient step sums the gradients of all ranks (one all-reduce,
// agents/algorithm.h). The parameters are therefore bit-identical on every rank after every
// update, and a run of W ranks x E envs computes what one process of W * E envs does up to
// the float summation order of the reductions. total_steps counts the steps of all ranks
// (an update is W * E * n_steps steps). Evaluation episodes are split over the ranks.
// Rank 0 alone writes the run directory (agents/run_dir.h); a checkpoint holds the env states
// of all ranks, so --resume continues exactly with the same world size and refuses another.
// A stop signal reaching any rank stops all of them at the same update. A rank that fails or
// dies ends every rank within train.dist_timeout_s with a message naming it
// (agents/communicator.h).
#ifndef VSL_AGENTS_TRAINER_H_
#define VSL_AGENTS_TRAINER_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "agents/distributed.h"
#include "agents/options.h"
#include "envs/vec_env.h"

namespace vsl::agents {

// Builds a vector env of num_envs environments; env i of Reset(seed) uses seed + i. The
// command line binds it to MakeVecEnv(root config, ...) (envs/env_factory.h).
using VecEnvFactory =
    std::function<std::unique_ptr<envs::VecEnv>(int num_envs, uint64_t seed, int threads)>;

constexpr uint64_t kEvalSeedOffset = 1000003;  // eval env seeds: train.seed + this
constexpr int kRecentEpisodes = 100;           // window of mean_return

struct TrainSetup {
  TrainOptions train;
  PolicyOptions agent;
  OutputOptions output;
  std::string config_text;  // the effective TOML, stored in config.toml and checkpoints
  bool progress = true;     // progress lines on stdout (rank 0)
  DistEnv dist;             // this process's rank (default: a single process)
};

// Reads [train], [agent] and [output] from a config (does not check for unknown keys).
TrainSetup TrainSetupFromConfig(const io::ConfigTable& root, const std::string& config_text);

enum class TrainStatus { kCompleted, kInterrupted, kDiverged };

// Where the wall time of one Run() went (seconds, this rank; issue 29's "profile first").
// The parts add up to wall_s but for `other_s` (progress lines, metrics rows, stop checks).
struct TrainProfile {
  int64_t updates = 0;              // updates this Run() made
  double rollout_env_s = 0.0;       // VecEnv::Step: the env, its observation pipeline
  double rollout_policy_s = 0.0;    // normalizer, noise, the policy's forward, bootstraps
  double rollout_buffer_s = 0.0;    // rollout buffer adds and the per-step env gather
  double gae_s = 0.0;               // last values and the returns / advantages
  double update_forward_s = 0.0;    // minibatch forwards and losses (the rest of Update)
  double update_backward_s = 0.0;   // backward passes (and the gradient all-reduce)
  double update_optimizer_s = 0.0;  // gradient clipping and Adam steps
  double evaluate_s = 0.0;          // the periodic evaluations
  double checkpoint_s = 0.0;        // snapshots and checkpoint / best writes
  double other_s = 0.0;             // the remainder of wall_s
  double wall_s = 0.0;
  // key=value lines (`profile_<part>_s=`, `profile_<part>_pct=`, `profile_updates=`) and one
  // table, for `vsl bench train` and `vsl train`'s last lines.
  std::string Format() const;
};

struct TrainOutcome {
  TrainStatus status = TrainStatus::kCompleted;
  int64_t updates = 0, steps = 0, episodes = 0;
  std::string last_checkpoint;  // path of the last checkpoint written (or loaded)
  std::string message;
  int world_size = 1;
  double wall_s = 0.0;       // of this Run()
  double allreduce_s = 0.0;  // inside all-reduces (gradients, stop flag), waits included
  double allgather_s = 0.0;  // inside all-gathers (per-step env outcomes, evaluations)
  TrainProfile profile;
  int exit_code() const { return status == TrainStatus::kDiverged ? 1 : 0; }
};

// Async-signal-safe stop flag.
void InstallStopSignalHandlers();  // SIGINT, SIGTERM -> RequestStop; second signal: default
void RequestStop();
bool StopRequested();
void ClearStopRequest();

class Trainer {
 public:
  // Joins the distributed run (setup.dist), builds the training env (and the eval env when
  // train.eval_every_updates > 0), the network and the optimizer; touches no file. Throws
  // vsl::InputError on bad options or an env whose spec does not fit, DistributedError when
  // the rendezvous fails. In a distributed run every message starts with "rank r/W: ".
  Trainer(TrainSetup setup, VecEnvFactory make_env);
  ~Trainer();
  Trainer(const Trainer&) = delete;
  Trainer& operator=(const Trainer&) = delete;

  // resume = false: a new run; the run dir must not hold a run yet (InputError).
  // resume = true: continues from the newest ckpt_<update>.pt in the run dir.
  TrainOutcome Run(bool resume);

  // Called after every completed update (tests use it to send a signal mid-run).
  void set_update_callback(std::function<void(int64_t update)> cb);

  int rank() const;
  int world_size() const;
  // FNV-1a of the bytes of every parameter and buffer of the policy: the same on every rank
  // of a distributed run after every update (the trainer checks it at every checkpoint).
  uint64_t ParameterDigest() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_TRAINER_H_
