// Training of the frontier Transformer (`vsl tse train`; paper, "Prediction Module",
// "Training Procedure"): binary cross-entropy on the per-segment frontier logits, Adam with
// a learning rate that warms up linearly and then decays, dropout between layers, mini-
// batches, and precision / recall / F1 on held-out days. No LibTorch in this header.
//
// Data: the samples of the TseDataset are split by day (a morning is never cut): the last
// ceil(val_fraction * days) day ids are the validation days, the rest train. The input
// normalization (speed and time-of-day mean / std) is computed on the training split and
// stored in the model. Every sequence has the same length S (fixed INRIX segments), so the
// paper's "batches of similar lengths to minimize padding" needs no padding at all here:
// mini-batches are random subsets of the training windows, reshuffled every epoch.
//
// Options: agents/tse/options.h ([tse.train], [tse.output]).
//
// Run directory (the conventions of `vsl train`, agents/trainer.h):
//   config.toml   the effective TSE config
//   metrics.csv   one row per epoch: epoch, steps, train_loss, lr, samples_per_s, wall_s
//   eval.csv      one row per epoch: epoch, steps, val_loss, precision, recall, f1,
//                 speed_mae_mps (filled profile vs truth), persistence_f1
//   ckpt_<epoch>.pt, best.pt (the best validation F1). Every file is written atomically.
// Checkpoint (a torch::serialize archive): vsl_tse_checkpoint_format, model, optimizer,
// arch_* (TseModelOptions, segments, history_steps), contract_* (segment_position_m,
// step_s, horizon_s, congested_speed_mps, min_speed_drop_mps, fill_*), epoch, step,
// best_f1, best_epoch, wall_s, shuffle_rng_state, default_rng_state (dropout), config.
// Exact resume: Run(true) continues from the newest ckpt_<epoch>.pt bit for bit (same
// dataset, same threads); CSV rows after that checkpoint are dropped. SIGINT / SIGTERM
// (agents::InstallStopSignalHandlers): a checkpoint at the end of the current epoch.
#ifndef VSL_AGENTS_TSE_TRAINER_H_
#define VSL_AGENTS_TSE_TRAINER_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "agents/trainer.h"
#include "agents/tse/options.h"
#include "src/tse/dataset.h"
#include "src/tse/speed_filling.h"

namespace vsl::agents {

struct TseTrainSetup {
  TseModelOptions model;
  TseTrainOptions train;
  tse::FillOptions fill;
  std::string run_dir = "checkpoints/runs/tse";
  std::string config_text;
  bool progress = true;
};

struct TseTrainOutcome {
  int exit_code = 0;  // 0 completed or stopped cleanly
  bool interrupted = false;
  int64_t epochs = 0, steps = 0;
  double best_f1 = 0.0;
  std::string last_checkpoint;
  std::string message;
};

class TseTrainer {
 public:
  // Validates the options and the dataset split (vsl::InputError); touches no file.
  TseTrainer(const TseTrainSetup& setup, const tse::TseDataset& data);
  ~TseTrainer();
  TseTrainer(const TseTrainer&) = delete;
  TseTrainer& operator=(const TseTrainer&) = delete;
  // resume = false: a new run (the run dir must not hold one); true: from the newest
  // ckpt_<epoch>.pt of the run dir.
  TseTrainOutcome Run(bool resume);
  // Called after every epoch (tests stop a run mid-way).
  void set_epoch_callback(std::function<void(int64_t epoch)> cb);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A checkpoint file, or a run directory (its best.pt, else its newest ckpt_<epoch>.pt).
std::string ResolveTseCheckpoint(const std::string& checkpoint_or_run_dir);

}  // namespace vsl::agents

#endif  // VSL_AGENTS_TSE_TRAINER_H_
