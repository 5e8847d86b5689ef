#include "agents/tse/checkpoint.h"

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {
constexpr const char* kFormatKey = "vsl_tse_checkpoint_format";
constexpr const char* kKind = "TSE checkpoint";
}  // namespace

std::string SerializeTseCheckpoint(const TseModelOptions& arch, const TseContract& c,
                                   const FrontierTransformerImpl& model,
                                   const torch::optim::Optimizer* optimizer,
                                   const TseCheckpointState& st) {
  ArchiveWriter a(kFormatKey, kTseCheckpointFormat);
  a.Module("model", model);
  if (optimizer) a.Optimizer("optimizer", *optimizer);
  a.Int("arch_d_model", arch.d_model);
  a.Int("arch_heads", arch.heads);
  a.Int("arch_layers", arch.layers);
  a.Int("arch_ffn_dim", arch.ffn_dim);
  a.Double("arch_dropout", arch.dropout);
  a.Int("arch_neighbor_segments", arch.neighbor_segments);
  a.Double("arch_threshold", arch.threshold);
  a.Doubles("contract_segment_position_m", c.segment_position_m);
  a.Int("contract_history_steps", c.history_steps);
  a.Double("contract_step_s", c.step_s);
  a.Double("contract_horizon_s", c.horizon_s);
  a.Double("contract_congested_speed_mps", c.congested_speed_mps);
  a.Double("contract_min_speed_drop_mps", c.min_speed_drop_mps);
  a.Double("contract_fill_max_match_distance_m", c.fill.max_match_distance_m);
  a.Double("contract_fill_new_frontier_speed_mps", c.fill.new_frontier_speed_mps);
  a.Int("contract_fill_vanish", c.fill.vanish == tse::VanishMode::kDissolve ? 1 : 0);
  a.Int("epoch", st.epoch);
  a.Int("step", st.step);
  a.Double("best_f1", st.best_f1);
  a.Int("best_epoch", st.best_epoch);
  a.Double("wall_s", st.wall_s);
  a.Tensor("shuffle_rng_state", st.shuffle_rng_state);
  a.Tensor("default_rng_state", st.default_rng_state);
  a.String("config", st.config_text);
  return a.Serialize();
}

TseCheckpointReader::TseCheckpointReader(const std::string& path)
    : archive_(ArchiveReader::FromFile(path, kKind, kFormatKey, kTseCheckpointFormat)) {
  ArchiveReader& a = archive_;
  arch_.d_model = static_cast<int>(a.Int("arch_d_model"));
  arch_.heads = static_cast<int>(a.Int("arch_heads"));
  arch_.layers = static_cast<int>(a.Int("arch_layers"));
  arch_.ffn_dim = static_cast<int>(a.Int("arch_ffn_dim"));
  arch_.dropout = a.Double("arch_dropout");
  arch_.neighbor_segments = static_cast<int>(a.Int("arch_neighbor_segments"));
  arch_.threshold = a.Double("arch_threshold");
  contract_.segment_position_m = a.Doubles("contract_segment_position_m");
  contract_.history_steps = static_cast<int>(a.Int("contract_history_steps"));
  contract_.step_s = a.Double("contract_step_s");
  contract_.horizon_s = a.Double("contract_horizon_s");
  contract_.congested_speed_mps = a.Double("contract_congested_speed_mps");
  contract_.min_speed_drop_mps = a.Double("contract_min_speed_drop_mps");
  contract_.fill.max_match_distance_m = a.Double("contract_fill_max_match_distance_m");
  contract_.fill.new_frontier_speed_mps = a.Double("contract_fill_new_frontier_speed_mps");
  // Optional (absent in the first checkpoints): "hold", the default.
  int64_t vanish = 0;
  contract_.fill.vanish = a.TryInt("contract_fill_vanish", &vanish) && vanish == 1
                              ? tse::VanishMode::kDissolve
                              : tse::VanishMode::kHold;
  state_.epoch = a.Int("epoch");
  state_.step = a.Int("step");
  state_.best_f1 = a.Double("best_f1");
  state_.best_epoch = a.Int("best_epoch");
  state_.wall_s = a.Double("wall_s");
  a.TryTensor("shuffle_rng_state", &state_.shuffle_rng_state);
  a.TryTensor("default_rng_state", &state_.default_rng_state);
  state_.config_text = a.String("config");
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
