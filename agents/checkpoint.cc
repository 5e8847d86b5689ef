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

// The checkpoint's entries after the sub-archives (the layout: checkpoint.h), once for both
// directions (agents/archive.h: ArchiveOut writes them, ArchiveIn reads them).
template <class Io, class Arch>
void ArchEntries(Io& io, Arch& arch) {
  io.Int("arch_obs_dim", arch.obs_dim);
  io.Double("arch_action_low", arch.action_low);
  io.Double("arch_action_high", arch.action_high);
  io.Doubles("arch_obs_positions_m", arch.obs_positions_m);
  io.Ints("arch_hidden_sizes", arch.options.hidden_sizes);
  io.String("arch_activation", arch.options.activation);
  io.Flag("arch_shared_trunk", arch.options.shared_trunk);
  io.Double("arch_log_std_init", arch.options.log_std_init);
  io.Double("arch_obs_clip", arch.options.obs_clip);
  io.Flag("arch_obs_norm", arch.options.obs_norm);
}

template <class Io, class State>
void StateEntries(Io& io, State& s) {
  io.OptionalTensor("sample_rng_state", s.sample_rng_state);
  io.OptionalTensor("default_rng_state", s.default_rng_state);
  // Checkpoints before distributed training have no world_size: one rank.
  int64_t world = static_cast<int64_t>(std::max<size_t>(1, s.env_states.size()));
  io.OptionalInt("world_size", world);
  if constexpr (Io::kReading) {
    if (world < 1 || world > 1000000) io.Fail("world_size", "is out of range");
    s.env_states.resize(static_cast<size_t>(world));
  }
  for (size_t r = 0; r < static_cast<size_t>(world); ++r) {
    if constexpr (Io::kReading)
      io.Bytes(RankEnvKey(r), s.env_states[r]);
    else
      io.Bytes(RankEnvKey(r), r < s.env_states.size() ? s.env_states[r] : std::string());
  }
  io.Floats("obs", s.obs);
  io.Doubles("ep_return", s.ep_return);
  io.Ints("ep_length", s.ep_length);
  io.Doubles("recent_returns", s.recent_returns);
  io.Int("update", s.update);
  io.Int("steps", s.steps);
  io.Int("episodes", s.episodes);
  io.Int("best_update", s.best_update);
  io.Double("wall_s", s.wall_s);
  io.Double("best_eval_return", s.best_eval_return);
  io.String("config", s.config_text);
}

}  // namespace

std::string SerializeCheckpoint(const PolicyArch& arch, const ActorCriticImpl& policy,
                                const torch::optim::Optimizer* optimizer,
                                const TrainingState& state) {
  return SerializeTrainerState(kFormatKey, kCheckpointFormat, policy, optimizer,
                               [&](ArchiveOut& out) {
                                 ArchEntries(out, arch);
                                 StateEntries(out, state);
                               });
}

void WriteCheckpoint(const std::string& path, const PolicyArch& arch, const ActorCriticImpl& policy,
                     const torch::optim::Optimizer* optimizer, const TrainingState& state) {
  util::WriteFileAtomic(path, SerializeCheckpoint(arch, policy, optimizer, state));
}

CheckpointReader::CheckpointReader(const std::string& path)
    : CheckpointReader(ArchiveReader::FromFile(path, kKind, kFormatKey, kCheckpointFormat)) {}

CheckpointReader::CheckpointReader(const std::string& bytes, const std::string& path)
    : CheckpointReader(
          ArchiveReader::FromBytes(bytes, path, kKind, kFormatKey, kCheckpointFormat)) {}

CheckpointReader::CheckpointReader(ArchiveReader archive)
    : path_(archive.name()), archive_(std::move(archive)) {
  ArchiveIn in(archive_);
  ArchEntries(in, arch_);
  StateEntries(in, state_);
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
