// Checkpoints of the TSE frontier Transformer (layout: agents/tse/trainer.h). One .pt file
// (a torch::serialize archive, written atomically by the trainer) with everything needed to
// continue a run exactly and to export the predictor: the weights and normalization, the
// Adam state, the architecture, the data contract and the training counters / RNG states.
#ifndef VSL_AGENTS_TSE_CHECKPOINT_H_
#define VSL_AGENTS_TSE_CHECKPOINT_H_

#include <torch/optim/optimizer.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "agents/archive.h"
#include "agents/tse/model.h"
#include "agents/tse/options.h"
#include "src/tse/speed_filling.h"

namespace vsl::agents {

constexpr int64_t kTseCheckpointFormat = 1;

// What the predictor promises its users (the exported file's attributes, export.h).
struct TseContract {
  std::vector<double> segment_position_m;
  int history_steps = 0;
  double step_s = 60.0, horizon_s = 180.0;
  double congested_speed_mps = 0.0, min_speed_drop_mps = 0.0;
  tse::FillOptions fill;
};

struct TseCheckpointState {
  int64_t epoch = 0;  // completed epochs
  int64_t step = 0;   // Adam steps
  double best_f1 = -1.0;
  int64_t best_epoch = -1;
  double wall_s = 0.0;
  torch::Tensor shuffle_rng_state;  // uint8
  torch::Tensor default_rng_state;  // uint8 (dropout)
  std::string config_text;
};

std::string SerializeTseCheckpoint(const TseModelOptions& arch, const TseContract& contract,
                                   const FrontierTransformerImpl& model,
                                   const torch::optim::Optimizer* optimizer,
                                   const TseCheckpointState& state);

class TseCheckpointReader {
 public:
  // vsl::InputError naming the file and the missing / bad entry.
  explicit TseCheckpointReader(const std::string& path);
  const TseModelOptions& arch() const { return arch_; }
  const TseContract& contract() const { return contract_; }
  const TseCheckpointState& state() const { return state_; }
  // A new network with the checkpoint's architecture and weights.
  FrontierTransformer MakeModel();
  void LoadModel(FrontierTransformerImpl& model);
  void LoadOptimizer(torch::optim::Optimizer& optimizer);

 private:
  ArchiveReader archive_;
  TseModelOptions arch_;
  TseContract contract_;
  TseCheckpointState state_;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_TSE_CHECKPOINT_H_
