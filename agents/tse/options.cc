#include "agents/tse/options.h"

#include <algorithm>
#include <cmath>

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

[[noreturn]] void BadModel(const char* key, const std::string& what) {
  throw KeyError(std::string("tse.model.") + key, what);
}
[[noreturn]] void BadTrain(const char* key, const std::string& what) {
  throw KeyError(std::string("tse.train.") + key, what);
}

}  // namespace

void TseModelOptions::Validate() const {
  if (d_model < 1 || d_model > 1024) BadModel("d_model", "must be in [1, 1024]");
  if (heads < 1 || d_model % heads != 0)
    BadModel("heads", "must be >= 1 and divide tse.model.d_model");
  if (layers < 0 || layers > 16) BadModel("layers", "must be in [0, 16]");
  if (ffn_dim < 1 || ffn_dim > 8192) BadModel("ffn_dim", "must be in [1, 8192]");
  if (!(dropout >= 0.0 && dropout < 1.0)) BadModel("dropout", "must lie in [0, 1)");
  if (neighbor_segments < 0 || neighbor_segments > 8)
    BadModel("neighbor_segments", "must be in [0, 8]");
  if (!(threshold > 0.0 && threshold < 1.0)) BadModel("threshold", "must lie in (0, 1)");
}

TseModelOptions TseModelOptions::FromConfig(const std::optional<io::ConfigTable>& tse) {
  TseModelOptions o;
  std::optional<io::ConfigTable> t;
  if (tse) t = tse->GetTable("model");
  if (t) {
    auto i32 = [&](const char* k, int def) { return t->GetInt32(k, def); };
    o.d_model = i32("d_model", o.d_model);
    o.heads = i32("heads", o.heads);
    o.layers = i32("layers", o.layers);
    o.ffn_dim = i32("ffn_dim", o.ffn_dim);
    o.dropout = t->GetDouble("dropout", o.dropout);
    o.neighbor_segments = i32("neighbor_segments", o.neighbor_segments);
    o.threshold = t->GetDouble("threshold", o.threshold);
    io::WithKeyLocations(t->config(), [&] { o.Validate(); });
  }
  o.Validate();
  return o;
}

void TseTrainOptions::Validate() const {
  if (epochs < 1 || epochs > 100000) BadTrain("epochs", "must be in [1, 100000]");
  if (batch_size < 1 || batch_size > 65536) BadTrain("batch_size", "must be in [1, 65536]");
  if (!(std::isfinite(learning_rate) && learning_rate > 0.0))
    BadTrain("learning_rate", "must be finite and > 0");
  if (warmup_steps < 0) BadTrain("warmup_steps", "must be >= 0");
  if (lr_schedule != "inverse_sqrt" && lr_schedule != "cosine" && lr_schedule != "constant")
    BadTrain("lr_schedule",
             "must be \"inverse_sqrt\", \"cosine\" or \"constant\", got \"" + lr_schedule + "\"");
  if (!(lr_final_fraction >= 0.0 && lr_final_fraction <= 1.0))
    BadTrain("lr_final_fraction", "must lie in [0, 1]");
  if (!(adam_beta1 >= 0.0 && adam_beta1 < 1.0)) BadTrain("adam_beta1", "must lie in [0, 1)");
  if (!(adam_beta2 >= 0.0 && adam_beta2 < 1.0)) BadTrain("adam_beta2", "must lie in [0, 1)");
  if (!(std::isfinite(adam_eps) && adam_eps > 0.0)) BadTrain("adam_eps", "must be > 0");
  if (!(std::isfinite(weight_decay) && weight_decay >= 0.0))
    BadTrain("weight_decay", "must be >= 0");
  if (!(std::isfinite(pos_weight) && pos_weight > 0.0)) BadTrain("pos_weight", "must be > 0");
  if (!(std::isfinite(max_grad_norm) && max_grad_norm >= 0.0))
    BadTrain("max_grad_norm", "must be >= 0");
  if (!(val_fraction > 0.0 && val_fraction < 1.0)) BadTrain("val_fraction", "must lie in (0, 1)");
  if (threads < 1 || threads > 256) BadTrain("threads", "must be in [1, 256]");
  if (checkpoint_every_epochs < 0) BadTrain("checkpoint_every_epochs", "must be >= 0");
  if (keep_checkpoints < 1) BadTrain("keep_checkpoints", "must be >= 1");
}

TseTrainOptions TseTrainOptions::FromConfig(const std::optional<io::ConfigTable>& tse) {
  TseTrainOptions o;
  std::optional<io::ConfigTable> t;
  if (tse) t = tse->GetTable("train");
  if (t) {
    o.epochs = t->GetInt32("epochs", o.epochs);
    o.batch_size = t->GetInt32("batch_size", o.batch_size);
    o.learning_rate = t->GetDouble("learning_rate", o.learning_rate);
    o.warmup_steps = t->GetInt32("warmup_steps", o.warmup_steps);
    o.lr_schedule = t->GetString("lr_schedule", o.lr_schedule);
    o.lr_final_fraction = t->GetDouble("lr_final_fraction", o.lr_final_fraction);
    o.adam_beta1 = t->GetDouble("adam_beta1", o.adam_beta1);
    o.adam_beta2 = t->GetDouble("adam_beta2", o.adam_beta2);
    o.adam_eps = t->GetDouble("adam_eps", o.adam_eps);
    o.weight_decay = t->GetDouble("weight_decay", o.weight_decay);
    o.pos_weight = t->GetDouble("pos_weight", o.pos_weight);
    o.max_grad_norm = t->GetDouble("max_grad_norm", o.max_grad_norm);
    o.val_fraction = t->GetDouble("val_fraction", o.val_fraction);
    const int64_t seed = t->GetInt("seed", static_cast<int64_t>(o.seed));
    if (seed < 0) t->Fail("seed", "must be >= 0");
    o.seed = static_cast<uint64_t>(seed);
    o.threads = t->GetInt32("threads", o.threads);
    o.checkpoint_every_epochs = t->GetInt32("checkpoint_every_epochs", o.checkpoint_every_epochs);
    o.keep_checkpoints = t->GetInt32("keep_checkpoints", o.keep_checkpoints);
    io::WithKeyLocations(t->config(), [&] { o.Validate(); });
  }
  o.Validate();
  return o;
}

double TseLearningRate(const TseTrainOptions& o, int64_t step, int64_t total_steps) {
  const double lr = o.learning_rate;
  const double w = static_cast<double>(o.warmup_steps);
  const double s = static_cast<double>(std::max<int64_t>(1, step));
  if (w > 0.0 && s <= w) return lr * s / w;  // linear warm-up
  if (o.lr_schedule == "constant") return lr;
  if (o.lr_schedule == "inverse_sqrt")
    return lr * std::sqrt(std::max(w, 1.0) / s);  // Vaswani eq. 3
  // Cosine (Loshchilov & Hutter 2017, no restarts) from the end of the warm-up to the last step.
  const double span = std::max(1.0, static_cast<double>(total_steps) - w);
  const double f = std::clamp((s - w) / span, 0.0, 1.0);
  const double lo = o.lr_final_fraction * lr;
  return lo + 0.5 * (lr - lo) * (1.0 + std::cos(M_PI * f));
}

}  // namespace vsl::agents
