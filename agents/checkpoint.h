// Training checkpoints: one .pt file (a torch::serialize archive, written atomically) with
// everything needed to continue a run bit for bit (same config, same thread count):
//
//   key                    content
//   vsl_checkpoint_format  int, kCheckpointFormat
//   model                  sub-archive: ActorCritic parameters and buffers (weights, log_std,
//                          obs_rms.mean / var / count)
//   optimizer              sub-archive: Adam state (step, exp_avg, exp_avg_sq per parameter)
//   arch_*                 what is needed to rebuild the network: obs_dim, action bounds,
//                          obs_positions_m, hidden_sizes, activation, shared_trunk, obs_clip,
//                          obs_norm, log_std_init
//   sample_rng_state       uint8 tensor: state of the trainer's torch generator (actions,
//                          minibatch permutations)
//   default_rng_state      uint8 tensor: at::detail::getDefaultCPUGenerator() state
//   world_size             int, the number of ranks that wrote it (absent: 1)
//   env_state              uint8 tensor: VecEnv::SaveState() bytes (of rank 0)
//   env_state_rank_<r>     uint8 tensor: the same of rank r = 1 .. world_size - 1
//   obs                    float32 [world_size * num_envs, obs_dim]: the current
//                          observations of all envs, rank by rank (agents/trainer.h)
//   ep_return, ep_length   float64 / int64 [world_size * num_envs]: running episode
//                          statistics
//   recent_returns         float64: the last completed episode returns (window)
//   update, steps, episodes, best_update (int); wall_s, best_eval_return (float)
//   config                 str: the effective config (TOML)
#ifndef VSL_AGENTS_CHECKPOINT_H_
#define VSL_AGENTS_CHECKPOINT_H_

#include <torch/optim/optimizer.h>

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "agents/archive.h"
#include "agents/options.h"
#include "agents/policy.h"

namespace vsl::agents {

constexpr int64_t kCheckpointFormat = 1;

// What is needed to rebuild the network and to export it.
struct PolicyArch {
  int obs_dim = 0;
  double action_low = 0.0, action_high = 0.0;
  std::vector<double> obs_positions_m;
  PolicyOptions options;
};

struct TrainingState {
  int64_t update = 0;  // completed updates
  int64_t steps = 0;   // environment steps (all envs of all ranks)
  int64_t episodes = 0;
  double wall_s = 0.0;
  std::vector<float> obs;  // world_size * num_envs * obs_dim
  std::vector<double> ep_return;
  std::vector<int64_t> ep_length;
  std::vector<double> recent_returns;
  double best_eval_return = -std::numeric_limits<double>::infinity();
  int64_t best_update = -1;
  std::vector<std::string> env_states;  // VecEnv::SaveState() of each rank
  torch::Tensor sample_rng_state;   // uint8
  torch::Tensor default_rng_state;  // uint8
  std::string config_text;
};

// Serializes a checkpoint to bytes (the trainer writes them with util::WriteFileAtomic, so a
// checkpoint and best.pt can share one serialization).
std::string SerializeCheckpoint(const PolicyArch& arch, const ActorCriticImpl& policy,
                                const torch::optim::Optimizer* optimizer,
                                const TrainingState& state);
void WriteCheckpoint(const std::string& path, const PolicyArch& arch,
                     const ActorCriticImpl& policy, const torch::optim::Optimizer* optimizer,
                     const TrainingState& state);

class CheckpointReader {
 public:
  // Throws vsl::InputError when the file is missing or is not a vsl checkpoint.
  explicit CheckpointReader(const std::string& path);
  // The same from a checkpoint file's bytes (rank 0 reads, every rank parses); `path`
  // names the file in messages.
  CheckpointReader(const std::string& bytes, const std::string& path);
  const PolicyArch& arch() const { return arch_; }
  const TrainingState& state() const { return state_; }
  // A new network with the checkpoint's architecture and weights.
  ActorCritic MakePolicy();
  // Loads the weights into an existing network of the same architecture.
  void LoadPolicy(ActorCriticImpl& policy);
  void LoadOptimizer(torch::optim::Optimizer& optimizer);
  const std::string& path() const { return path_; }

 private:
  explicit CheckpointReader(ArchiveReader archive);
  std::string path_;
  ArchiveReader archive_;
  PolicyArch arch_;
  TrainingState state_;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_CHECKPOINT_H_
