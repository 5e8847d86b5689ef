// Options of the learning side (policy network, A2C/PPO, training loop, run directory).
// Every hyperparameter is a field here with a default and a config key; nothing is global.
// The documented defaults follow CleanRL's continuous-action PPO (ppo_continuous_action.py)
// where the paper (Algorithm "RL Policy Training Procedure") does not fix a value.
//
// [agent]                       (PolicyOptions)
//   hidden_sizes = [64, 64]     hidden layer widths of the MLP trunk(s); [] = linear heads
//   activation   = "tanh"       "tanh" | "relu"
//   shared_trunk = false        true: actor and critic share the trunk; false: two trunks
//   log_std_init = -0.5         initial log std of the pre-squash Gaussian (state independent)
//   obs_clip     = 10.0         normalized observations are clipped to [-obs_clip, obs_clip]
//   obs_norm     = true         running mean/var observation normalization (Welford/Chan)
//
// [train]                       (TrainOptions)
//   algorithm          = "ppo"  "ppo" (PPO-clip, Schulman et al. 2017) | "a2c" (the paper's
//                               TD actor-critic, batched; n_steps=1 & gae_lambda=0 is TD(0))
//   learner            = "flat" PPO's update: "flat" (agents/flat_learner.h, hand-written on
//                               flat buffers; a distributed run, A2C or hidden_sizes = []
//                               use LibTorch's) | "libtorch" (autograd and torch::optim)
//   total_steps        = 100000 environment steps over all envs of all ranks
//   num_envs           = 8      parallel environments of the vector env (of each rank: a
//                               run of W ranks steps W * num_envs envs)
//   n_steps            = 64     vector steps per rollout (batch = num_envs * n_steps)
//   gamma              = 0.99   discount factor
//   gae_lambda         = 0.95   GAE lambda (0 = TD(0) targets, 1 = n-step returns)
//   learning_rate      = 3e-4   Adam base learning rate
//   adam_eps           = 1e-5   Adam epsilon
//   warmup_updates     = 0      linear warm-up of the lr over this many updates
//   lr_schedule        = "linear"  decay after warm-up: "constant" | "linear" | "cosine"
//   lr_final_fraction  = 0.0    lr at the last update as a fraction of learning_rate
//   ent_coef           = 0.0    entropy bonus coefficient
//   log_std_schedule   = "learned"  the policy's log std: "learned" (a parameter of the loss) |
//                               "linear" (not learned: agent.log_std_init at the first update
//                               to log_std_final at the last, so the late rollouts that the
//                               critic's targets come from carry less exploration noise)
//   log_std_final      = -2.0   the "linear" schedule's log std at the last update
//   vf_coef            = 0.5    value loss coefficient
//   max_grad_norm      = 0.5    global gradient-norm clip (0 = off)
//   normalize_advantages = true per-minibatch advantage normalization (skipped for one sample)
//   ppo_epochs         = 10     PPO epochs per rollout
//   minibatches        = 4      PPO minibatches per epoch (must divide the batch)
//   clip_range         = 0.2    PPO ratio clip epsilon
//   clip_range_vf      = 0.0    PPO value clip around the old value (0 = off)
//   target_kl          = 0.0    stop the PPO epochs early when approx_kl > target_kl (0 = off)
//   seed               = 1      seeds weights, sampling and the environments
//   threads            = 1      torch intra-op threads and env threads (results are exact
//                               for a fixed thread count)
//   checkpoint_every_updates = 50  periodic checkpoint ckpt_<update>.pt (0 = only at the end)
//   keep_checkpoints   = 3      most recent periodic checkpoints kept (best.pt is extra)
//   eval_every_updates = 0      deterministic evaluation every this many updates (0 = off)
//   eval_episodes      = 4      episodes per evaluation (one per eval env)
//   eval_max_steps     = 100000 step cap of an evaluation episode if the env has no limit
//   log_every_updates  = 10     plain progress line period when stdout is not a TTY
//   dist_timeout_s     = 300    distributed runs (agents/distributed.h): the longest wait for
//                               any collective; past it every rank stops with an error
//                               naming the rank that failed
//   dist_rendezvous_timeout_s = 0  the longest wait for every rank to join (0 = as
//                               dist_timeout_s): ranks a scheduler starts late need not
//                               lengthen the collectives' bound (torchrun's join timeout)
//
// [output]                      (OutputOptions)
//   run_dir = "checkpoints/run" run directory (config.toml, metrics.csv, eval.csv, ckpt_*.pt)
#ifndef VSL_AGENTS_OPTIONS_H_
#define VSL_AGENTS_OPTIONS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "src/io/config.h"

namespace vsl::agents {

struct PolicyOptions {
  std::vector<int> hidden_sizes = {64, 64};
  std::string activation = "tanh";
  bool shared_trunk = false;
  double log_std_init = -0.5;
  double obs_clip = 10.0;
  bool obs_norm = true;

  // Throws vsl::InputError naming the agent.* key.
  void Validate() const;
  // Reads the [agent] table (absent -> defaults) and validates.
  static PolicyOptions FromConfig(const io::ConfigTable& root);
};

struct TrainOptions {
  std::string algorithm = "ppo";
  std::string learner = "flat";
  int64_t total_steps = 100000;
  int num_envs = 8;
  int n_steps = 64;
  double gamma = 0.99;
  double gae_lambda = 0.95;
  double learning_rate = 3e-4;
  double adam_eps = 1e-5;
  int warmup_updates = 0;
  std::string lr_schedule = "linear";
  double lr_final_fraction = 0.0;
  double ent_coef = 0.0;
  std::string log_std_schedule = "learned";
  double log_std_final = -2.0;
  double vf_coef = 0.5;
  double max_grad_norm = 0.5;
  bool normalize_advantages = true;
  int ppo_epochs = 10;
  int minibatches = 4;
  double clip_range = 0.2;
  double clip_range_vf = 0.0;
  double target_kl = 0.0;
  uint64_t seed = 1;
  int threads = 1;
  int checkpoint_every_updates = 50;
  int keep_checkpoints = 3;
  int eval_every_updates = 0;
  int eval_episodes = 4;
  int64_t eval_max_steps = 100000;
  int log_every_updates = 10;
  double dist_timeout_s = 300.0;
  double dist_rendezvous_timeout_s = 0.0;
  // The rendezvous bound in effect: dist_rendezvous_timeout_s, or dist_timeout_s for 0.
  double rendezvous_timeout_s() const {
    return dist_rendezvous_timeout_s > 0.0 ? dist_rendezvous_timeout_s : dist_timeout_s;
  }

  // Environment steps per update over `world_size` ranks.
  int64_t batch_size(int world_size = 1) const {
    return static_cast<int64_t>(world_size) * num_envs * n_steps;
  }
  // ceil(total_steps / batch_size): the last rollout may overshoot total_steps.
  int64_t total_updates(int world_size = 1) const {
    return (total_steps + batch_size(world_size) - 1) / batch_size(world_size);
  }

  void Validate() const;  // throws vsl::InputError naming the train.* key
  static TrainOptions FromConfig(const io::ConfigTable& root);
};

struct OutputOptions {
  std::string run_dir = "checkpoints/run";
  void Validate() const;
  static OutputOptions FromConfig(const io::ConfigTable& root);
};

// Learning-rate schedule: linear warm-up from learning_rate/warmup_updates to learning_rate
// over the first warmup_updates updates, then "constant", "linear" or "cosine" (Loshchilov &
// Hutter 2017, without restarts) decay towards lr_final_fraction * learning_rate, reached one
// update after the last (so the last update does not run at a final rate of 0, as in CleanRL's
// annealing). `update` counts from 0; the run has o.total_updates(world_size) updates.
double LearningRateAt(const TrainOptions& o, int64_t update, int world_size = 1);

// log_std_schedule = "linear": the log std of update `update` (from 0), linear in the
// update count, log_std_init + (log_std_final - log_std_init) * update / (U - 1) over the
// run's U updates (log_std_init for U = 1; held at log_std_final past the last).
double LogStdAt(const TrainOptions& o, double log_std_init, int64_t update, int world_size = 1);

}  // namespace vsl::agents

#endif  // VSL_AGENTS_OPTIONS_H_
