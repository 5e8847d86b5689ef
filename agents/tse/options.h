// Options of the TSE frontier predictor (agents/tse/model.h) and of its training
// (agents/tse/trainer.h); every key is documented here and in configs/tse.toml. No
// LibTorch in this header.
//
// [tse.model]                          (TseModelOptions)
//   d_model = 32                       embedding width D (divisible by heads)
//   heads = 4                          attention heads
//   layers = 2                         encoder layers
//   ffn_dim = 64                       position-wise feed-forward width
//   dropout = 0.1                      dropout after the embedding and every sub-layer
//   neighbor_segments = 1              the embedding of segment j sees segments j-k..j+k
//   threshold = 0.5                    probability above which a segment is a frontier
//
// [tse.train]                          (TseTrainOptions)
//   epochs = 20                        passes over the training windows
//   batch_size = 64                    windows per Adam step
//   learning_rate = 0.001              peak learning rate (after the warm-up)
//   warmup_steps = 200                 linear warm-up from learning_rate / warmup_steps
//   lr_schedule = "inverse_sqrt"       then: "inverse_sqrt" (Vaswani et al. 2017 eq. 3:
//                                      lr * sqrt(warmup / step)), "cosine" (to
//                                      lr_final_fraction * lr at the last step), "constant"
//   lr_final_fraction = 0.05           cosine only
//   adam_beta1 = 0.9, adam_beta2 = 0.98, adam_eps = 1e-9   (Vaswani et al. 2017, 5.3)
//   weight_decay = 0.0                 Adam L2 penalty
//   pos_weight = 1.0                   BCE weight of the positive (frontier) class
//   max_grad_norm = 1.0                global gradient-norm clip (0 = off)
//   val_fraction = 0.2                 share of days held out for validation (0 < f < 1)
//   seed = 1                           weights, shuffling, dropout
//   threads = 1                        torch intra-op threads (exact resume needs the same)
//   checkpoint_every_epochs = 5        ckpt_<epoch>.pt (and always at the end / on a stop)
//   keep_checkpoints = 3               newest periodic checkpoints kept (best.pt is extra)
// [tse.output] run_dir = "checkpoints/runs/tse"
//
#ifndef VSL_AGENTS_TSE_OPTIONS_H_
#define VSL_AGENTS_TSE_OPTIONS_H_

#include <cstdint>
#include <optional>
#include <string>

#include "src/io/config.h"
#include "src/io/config_fields.h"

namespace vsl::agents {

struct TseModelOptions {
  int d_model = 32;
  int heads = 4;
  int layers = 2;
  int ffn_dim = 64;
  double dropout = 0.1;
  int neighbor_segments = 1;
  double threshold = 0.5;
  void Validate() const;  // vsl::InputError naming tse.model.<key>
  // tse: the [tse] table (its [tse.model] sub-table; absent -> defaults).
  static TseModelOptions FromConfig(const std::optional<io::ConfigTable>& tse);

  // [tse.model]'s keys, bound to the fields with their bounds (src/io/config_fields.h).
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("d_model", o.d_model, io::InRange(1, 1024));
    f("heads", o.heads);
    f.Check("heads", o.heads >= 1 && o.d_model % o.heads == 0,
            "must be >= 1 and divide tse.model.d_model");
    f("layers", o.layers, io::InRange(0, 16));
    f("ffn_dim", o.ffn_dim, io::InRange(1, 8192));
    f("dropout", o.dropout, io::LiesIn('[', 0, 1, ')'));
    f("neighbor_segments", o.neighbor_segments, io::InRange(0, 8));
    f("threshold", o.threshold, io::LiesIn('(', 0, 1, ')'));
  }
};

struct TseTrainOptions {
  int epochs = 20;
  int batch_size = 64;
  double learning_rate = 1e-3;
  int warmup_steps = 200;
  std::string lr_schedule = "inverse_sqrt";
  double lr_final_fraction = 0.05;
  double adam_beta1 = 0.9, adam_beta2 = 0.98, adam_eps = 1e-9;
  double weight_decay = 0.0;
  double pos_weight = 1.0;
  double max_grad_norm = 1.0;
  double val_fraction = 0.2;
  uint64_t seed = 1;
  int threads = 1;
  int checkpoint_every_epochs = 5;
  int keep_checkpoints = 3;
  void Validate() const;  // vsl::InputError naming tse.train.<key>
  static TseTrainOptions FromConfig(const std::optional<io::ConfigTable>& tse);

  // [tse.train]'s keys, bound to the fields with their bounds (src/io/config_fields.h).
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("epochs", o.epochs, io::InRange(1, 100000));
    f("batch_size", o.batch_size, io::InRange(1, 65536));
    f("learning_rate", o.learning_rate, io::FiniteAbove(0));
    f("warmup_steps", o.warmup_steps, io::AtLeast(0));
    f("lr_schedule", o.lr_schedule);
    f.Check(
        "lr_schedule",
        o.lr_schedule == "inverse_sqrt" || o.lr_schedule == "cosine" || o.lr_schedule == "constant",
        "must be \"inverse_sqrt\", \"cosine\" or \"constant\", got \"" + o.lr_schedule + "\"");
    f("lr_final_fraction", o.lr_final_fraction, io::LiesIn('[', 0, 1, ']'));
    f("adam_beta1", o.adam_beta1, io::LiesIn('[', 0, 1, ')'));
    f("adam_beta2", o.adam_beta2, io::LiesIn('[', 0, 1, ')'));
    f("adam_eps", o.adam_eps, io::Above(0));
    f("weight_decay", o.weight_decay, io::AtLeast(0));
    f("pos_weight", o.pos_weight, io::Above(0));
    f("max_grad_norm", o.max_grad_norm, io::AtLeast(0));
    f("val_fraction", o.val_fraction, io::LiesIn('(', 0, 1, ')'));
    f("seed", o.seed);  // >= 0, refused when read (the field is unsigned)
    f("threads", o.threads, io::InRange(1, 256));
    f("checkpoint_every_epochs", o.checkpoint_every_epochs, io::AtLeast(0));
    f("keep_checkpoints", o.keep_checkpoints, io::AtLeast(1));
  }
};

// Learning rate at Adam step `step` (1-based) of `total_steps` (see [tse.train] above).
double TseLearningRate(const TseTrainOptions& o, int64_t step, int64_t total_steps);

}  // namespace vsl::agents

#endif  // VSL_AGENTS_TSE_OPTIONS_H_
