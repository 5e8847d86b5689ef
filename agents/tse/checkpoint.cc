#include "agents/tse/checkpoint.h"

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {
constexpr const char* kFormatKey = "vsl_tse_checkpoint_format";
constexpr const char* kKind = "TSE checkpoint";

// The checkpoint's entries after the sub-archives, once for both directions
// (agents/archive.h: ArchiveOut writes them, ArchiveIn reads them).
template <class Io, class Arch, class Contract, class State>
void Entries(Io& io, Arch& arch, Contract& c, State& st) {
  io.Int("arch_d_model", arch.d_model);
  io.Int("arch_heads", arch.heads);
  io.Int("arch_layers", arch.layers);
  io.Int("arch_ffn_dim", arch.ffn_dim);
  io.Double("arch_dropout", arch.dropout);
  io.Int("arch_neighbor_segments", arch.neighbor_segments);
  io.Double("arch_threshold", arch.threshold);
  io.Doubles("contract_segment_position_m", c.segment_position_m);
  io.Int("contract_history_steps", c.history_steps);
  io.Double("contract_step_s", c.step_s);
  io.Double("contract_horizon_s", c.horizon_s);
  io.Double("contract_congested_speed_mps", c.congested_speed_mps);
  io.Double("contract_min_speed_drop_mps", c.min_speed_drop_mps);
  io.Double("contract_fill_max_match_distance_m", c.fill.max_match_distance_m);
  io.Double("contract_fill_new_frontier_speed_mps", c.fill.new_frontier_speed_mps);
  // Optional (absent in the first checkpoints): "hold", the default.
  int64_t dissolve = 0;
  if constexpr (!Io::kReading) dissolve = c.fill.vanish == tse::VanishMode::kDissolve ? 1 : 0;
  io.OptionalInt("contract_fill_vanish", dissolve);
  if constexpr (Io::kReading)
    c.fill.vanish = dissolve == 1 ? tse::VanishMode::kDissolve : tse::VanishMode::kHold;
  io.Int("epoch", st.epoch);
  io.Int("step", st.step);
  io.Double("best_f1", st.best_f1);
  io.Int("best_epoch", st.best_epoch);
  io.Double("wall_s", st.wall_s);
  io.OptionalTensor("shuffle_rng_state", st.shuffle_rng_state);
  io.OptionalTensor("default_rng_state", st.default_rng_state);
  io.String("config", st.config_text);
}

}  // namespace

std::string SerializeTseCheckpoint(const TseModelOptions& arch, const TseContract& c,
                                   const FrontierTransformerImpl& model,
                                   const torch::optim::Optimizer* optimizer,
                                   const TseCheckpointState& st) {
  return SerializeTrainerState(kFormatKey, kTseCheckpointFormat, model, optimizer,
                               [&](ArchiveOut& out) { Entries(out, arch, c, st); });
}

TseCheckpointReader::TseCheckpointReader(const std::string& path)
    : archive_(ArchiveReader::FromFile(path, kKind, kFormatKey, kTseCheckpointFormat)) {
  ArchiveIn in(archive_);
  Entries(in, arch_, contract_, state_);
  try {
    arch_.Validate();
  } catch (const InputError& e) {
    throw InputError(path + ": invalid architecture in TSE checkpoint: " + e.what());
  }
}

FrontierTransformer TseCheckpointReader::MakeModel() {
  FrontierTransformer m(arch_, static_cast<int>(contract_.segment_position_m.size()),
                        contract_.history_steps);
  LoadModel(*m);
  return m;
}

void TseCheckpointReader::LoadModel(FrontierTransformerImpl& model) {
  archive_.LoadModule("model", model);
}

void TseCheckpointReader::LoadOptimizer(torch::optim::Optimizer& optimizer) {
  archive_.LoadOptimizer("optimizer", optimizer);
}

}  // namespace vsl::agents
