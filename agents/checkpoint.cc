#include "agents/checkpoint.h"

#include <algorithm>

#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

constexpr const char* kFormatKey = "vsl_checkpoint_format";
constexpr const char* kKind = "training checkpoint";

std::string RankEnvKey(size_t r) {
  return r == 0 ? std::string("env_state") : "env_state_rank_" + std::to_string(r);
}

}  // namespace

std::string SerializeCheckpoint(const PolicyArch& arch, const ActorCriticImpl& policy,
                                const torch::optim::Optimizer* optimizer,
                                const TrainingState& state) {
  ArchiveWriter a(kFormatKey, kCheckpointFormat);
  a.Module("model", policy);
  if (optimizer != nullptr) a.Optimizer("optimizer", *optimizer);
  a.Int("arch_obs_dim", arch.obs_dim);
  a.Double("arch_action_low", arch.action_low);
  a.Double("arch_action_high", arch.action_high);
  a.Doubles("arch_obs_positions_m", arch.obs_positions_m);
  a.Ints("arch_hidden_sizes", std::vector<int64_t>(arch.options.hidden_sizes.begin(),
                                                   arch.options.hidden_sizes.end()));
  a.String("arch_activation", arch.options.activation);
  a.Int("arch_shared_trunk", arch.options.shared_trunk ? 1 : 0);
  a.Double("arch_log_std_init", arch.options.log_std_init);
  a.Double("arch_obs_clip", arch.options.obs_clip);
  a.Int("arch_obs_norm", arch.options.obs_norm ? 1 : 0);

  a.Tensor("sample_rng_state", state.sample_rng_state);
  a.Tensor("default_rng_state", state.default_rng_state);
  const size_t world = std::max<size_t>(1, state.env_states.size());
  a.Int("world_size", static_cast<int64_t>(world));
  for (size_t r = 0; r < world; ++r)
    a.Bytes(RankEnvKey(r), r < state.env_states.size() ? state.env_states[r] : std::string());
  a.Floats("obs", state.obs);
  a.Doubles("ep_return", state.ep_return);
  a.Ints("ep_length", state.ep_length);
  a.Doubles("recent_returns", state.recent_returns);
  a.Int("update", state.update);
  a.Int("steps", state.steps);
  a.Int("episodes", state.episodes);
  a.Int("best_update", state.best_update);
  a.Double("wall_s", state.wall_s);
  a.Double("best_eval_return", state.best_eval_return);
  a.String("config", state.config_text);
  return a.Serialize();
}

void WriteCheckpoint(const std::string& path, const PolicyArch& arch,
                     const ActorCriticImpl& policy, const torch::optim::Optimizer* optimizer,
                     const TrainingState& state) {
  util::WriteFileAtomic(path, SerializeCheckpoint(arch, policy, optimizer, state));
}

CheckpointReader::CheckpointReader(const std::string& path)
    : CheckpointReader(ArchiveReader::FromFile(path, kKind, kFormatKey, kCheckpointFormat)) {}

CheckpointReader::CheckpointReader(const std::string& bytes, const std::string& path)
    : CheckpointReader(
          ArchiveReader::FromBytes(bytes, path, kKind, kFormatKey, kCheckpointFormat)) {}

CheckpointReader::CheckpointReader(ArchiveReader archive)
    : path_(archive.name()), archive_(std::move(archive)) {
  ArchiveReader& a = archive_;
  arch_.obs_dim = static_cast<int>(a.Int("arch_obs_dim"));
  arch_.action_low = a.Double("arch_action_low");
  arch_.action_high = a.Double("arch_action_high");
  arch_.obs_positions_m = a.Doubles("arch_obs_positions_m");
  arch_.options.hidden_sizes.clear();
  for (int64_t h : a.Ints("arch_hidden_sizes"))
    arch_.options.hidden_sizes.push_back(static_cast<int>(h));
  arch_.options.activation = a.String("arch_activation");
  arch_.options.shared_trunk = a.Int("arch_shared_trunk") != 0;
  arch_.options.log_std_init = a.Double("arch_log_std_init");
  arch_.options.obs_clip = a.Double("arch_obs_clip");
  arch_.options.obs_norm = a.Int("arch_obs_norm") != 0;

  a.TryTensor("sample_rng_state", &state_.sample_rng_state);
  a.TryTensor("default_rng_state", &state_.default_rng_state);
  int64_t world = 1;  // checkpoints before distributed training have no world_size
  a.TryInt("world_size", &world);
  if (world < 1 || world > 1000000) a.Fail("world_size", "is out of range");
  for (int64_t r = 0; r < world; ++r) state_.env_states.push_back(a.Bytes(RankEnvKey(r)));
  state_.obs = a.Floats("obs");
  state_.ep_return = a.Doubles("ep_return");
  state_.ep_length = a.Ints("ep_length");
  state_.recent_returns = a.Doubles("recent_returns");
  state_.update = a.Int("update");
  state_.steps = a.Int("steps");
  state_.episodes = a.Int("episodes");
  state_.best_update = a.Int("best_update");
  state_.wall_s = a.Double("wall_s");
  state_.best_eval_return = a.Double("best_eval_return");
  state_.config_text = a.String("config");
  try {
    arch_.options.Validate();
  } catch (const InputError& e) {
    throw InputError(path_ + ": invalid architecture in checkpoint: " + e.what());
  }
}

ActorCritic CheckpointReader::MakePolicy() {
  ActorCritic p(arch_.obs_dim, arch_.action_low, arch_.action_high, arch_.options);
  LoadPolicy(*p);
  return p;
}

void CheckpointReader::LoadPolicy(ActorCriticImpl& policy) { archive_.LoadModule("model", policy); }

void CheckpointReader::LoadOptimizer(torch::optim::Optimizer& optimizer) {
  archive_.LoadOptimizer("optimizer", optimizer);
}

}  // namespace vsl::agents
