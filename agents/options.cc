#include "agents/options.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

// Validation reports through `fail(key, message)`: from a config it names file:line (via
// ConfigTable::Fail), otherwise just the dotted key.
using FailFn = std::function<void(const std::string& key, const std::string& message)>;

FailFn PlainFail(const std::string& table) {
  return [table](const std::string& key, const std::string& message) {
    throw InputError("key '" + table + "." + key + "': " + message);
  };
}

FailFn TableFail(const io::ConfigTable& t) {
  return [t](const std::string& key, const std::string& message) { t.Fail(key, message); };
}

template <typename T>
std::string Str(T v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

void ValidatePolicy(const PolicyOptions& o, const FailFn& fail) {
  for (int h : o.hidden_sizes)
    if (h < 1 || h > 65536) fail("hidden_sizes", "layer width " + Str(h) + " not in [1, 65536]");
  if (o.activation != "tanh" && o.activation != "relu")
    fail("activation", "'" + o.activation + "' is not one of \"tanh\", \"relu\"");
  if (!(o.log_std_init >= -20.0 && o.log_std_init <= 2.0))
    fail("log_std_init", "value " + Str(o.log_std_init) + " out of range [-20, 2]");
  if (!(o.obs_clip > 0.0)) fail("obs_clip", "value " + Str(o.obs_clip) + " must be > 0");
}

void ValidateTrain(const TrainOptions& o, const FailFn& fail) {
  if (o.algorithm != "ppo" && o.algorithm != "a2c")
    fail("algorithm", "'" + o.algorithm + "' is not one of \"ppo\", \"a2c\"");
  if (o.learner != "flat" && o.learner != "libtorch")
    fail("learner", "'" + o.learner + "' is not one of \"flat\", \"libtorch\"");
  if (o.total_steps < 1) fail("total_steps", "value " + Str(o.total_steps) + " must be >= 1");
  if (o.num_envs < 1 || o.num_envs > 65536)
    fail("num_envs", "value " + Str(o.num_envs) + " out of range [1, 65536]");
  if (o.n_steps < 1 || o.n_steps > 1000000)
    fail("n_steps", "value " + Str(o.n_steps) + " out of range [1, 1000000]");
  if (!(o.gamma >= 0.0 && o.gamma <= 1.0))
    fail("gamma", "value " + Str(o.gamma) + " out of range [0, 1]");
  if (!(o.gae_lambda >= 0.0 && o.gae_lambda <= 1.0))
    fail("gae_lambda", "value " + Str(o.gae_lambda) + " out of range [0, 1]");
  if (!(o.learning_rate > 0.0 && o.learning_rate <= 1.0))
    fail("learning_rate", "value " + Str(o.learning_rate) + " out of range (0, 1]");
  if (!(o.adam_eps > 0.0 && o.adam_eps < 1.0))
    fail("adam_eps", "value " + Str(o.adam_eps) + " out of range (0, 1)");
  if (o.warmup_updates < 0)
    fail("warmup_updates", "value " + Str(o.warmup_updates) + " must be >= 0");
  if (o.lr_schedule != "constant" && o.lr_schedule != "linear" && o.lr_schedule != "cosine")
    fail("lr_schedule",
         "'" + o.lr_schedule + "' is not one of \"constant\", \"linear\", \"cosine\"");
  if (!(o.lr_final_fraction >= 0.0 && o.lr_final_fraction <= 1.0))
    fail("lr_final_fraction", "value " + Str(o.lr_final_fraction) + " out of range [0, 1]");
  if (!(o.ent_coef >= 0.0)) fail("ent_coef", "value " + Str(o.ent_coef) + " must be >= 0");
  if (!(o.vf_coef >= 0.0)) fail("vf_coef", "value " + Str(o.vf_coef) + " must be >= 0");
  if (!(o.max_grad_norm >= 0.0))
    fail("max_grad_norm", "value " + Str(o.max_grad_norm) + " must be >= 0 (0 = off)");
  if (o.ppo_epochs < 1) fail("ppo_epochs", "value " + Str(o.ppo_epochs) + " must be >= 1");
  if (o.minibatches < 1) fail("minibatches", "value " + Str(o.minibatches) + " must be >= 1");
  if (o.algorithm == "ppo" && o.num_envs >= 1 && o.n_steps >= 1 &&
      o.batch_size() % o.minibatches != 0)
    fail("minibatches", "value " + Str(o.minibatches) + " does not divide the batch num_envs * " +
                            "n_steps = " + Str(o.batch_size()));
  if (!(o.clip_range > 0.0 && o.clip_range < 1.0))
    fail("clip_range", "value " + Str(o.clip_range) + " out of range (0, 1)");
  if (!(o.clip_range_vf >= 0.0))
    fail("clip_range_vf", "value " + Str(o.clip_range_vf) + " must be >= 0 (0 = off)");
  if (!(o.target_kl >= 0.0))
    fail("target_kl", "value " + Str(o.target_kl) + " must be >= 0 (0 = off)");
  if (o.threads < 1 || o.threads > 1024)
    fail("threads", "value " + Str(o.threads) + " out of range [1, 1024]");
  if (o.checkpoint_every_updates < 0)
    fail("checkpoint_every_updates",
         "value " + Str(o.checkpoint_every_updates) + " must be >= 0 (0 = only at the end)");
  if (o.keep_checkpoints < 1)
    fail("keep_checkpoints", "value " + Str(o.keep_checkpoints) + " must be >= 1");
  if (o.eval_every_updates < 0)
    fail("eval_every_updates", "value " + Str(o.eval_every_updates) + " must be >= 0 (0 = off)");
  if (o.eval_episodes < 1 || o.eval_episodes > 65536)
    fail("eval_episodes", "value " + Str(o.eval_episodes) + " out of range [1, 65536]");
  if (o.eval_max_steps < 1)
    fail("eval_max_steps", "value " + Str(o.eval_max_steps) + " must be >= 1");
  if (o.log_every_updates < 1)
    fail("log_every_updates", "value " + Str(o.log_every_updates) + " must be >= 1");
  if (!(o.dist_timeout_s >= 0.1 && o.dist_timeout_s <= 86400.0))
    fail("dist_timeout_s", "value " + Str(o.dist_timeout_s) + " out of range [0.1, 86400]");
  if (!(o.dist_rendezvous_timeout_s == 0.0 ||
        (o.dist_rendezvous_timeout_s >= 0.1 && o.dist_rendezvous_timeout_s <= 86400.0)))
    fail("dist_rendezvous_timeout_s", "value " + Str(o.dist_rendezvous_timeout_s) +
                                          " must be 0 (as dist_timeout_s) or in [0.1, 86400]");
}

void ValidateOutput(const OutputOptions& o, const FailFn& fail) {
  if (o.run_dir.empty()) fail("run_dir", "must not be empty");
}

// Integer getter with int range check (the TOML integer is 64-bit).
int GetIntIn(const io::ConfigTable& t, const std::string& key, int def, int lo, int hi) {
  const int64_t v = t.GetInt(key, def);
  if (v < lo || v > hi)
    t.Fail(key, "value " + Str(v) + " out of range [" + Str(lo) + ", " + Str(hi) + "]");
  return static_cast<int>(v);
}

}  // namespace

void PolicyOptions::Validate() const { ValidatePolicy(*this, PlainFail("agent")); }
void TrainOptions::Validate() const { ValidateTrain(*this, PlainFail("train")); }
void OutputOptions::Validate() const { ValidateOutput(*this, PlainFail("output")); }

PolicyOptions PolicyOptions::FromConfig(const io::ConfigTable& root) {
  PolicyOptions o;
  const auto t = root.GetTable("agent");
  if (!t) return o;
  if (t->Has("hidden_sizes")) {
    o.hidden_sizes.clear();
    for (double h : t->GetDoubleArray("hidden_sizes")) {
      if (h != std::floor(h) || h < 1 || h > 65536)
        t->Fail("hidden_sizes", "layer width " + Str(h) + " is not an integer in [1, 65536]");
      o.hidden_sizes.push_back(static_cast<int>(h));
    }
  }
  o.activation = t->GetString("activation", o.activation);
  o.shared_trunk = t->GetBool("shared_trunk", o.shared_trunk);
  o.log_std_init = t->GetDouble("log_std_init", o.log_std_init);
  o.obs_clip = t->GetDouble("obs_clip", o.obs_clip);
  o.obs_norm = t->GetBool("obs_norm", o.obs_norm);
  ValidatePolicy(o, TableFail(*t));
  return o;
}

TrainOptions TrainOptions::FromConfig(const io::ConfigTable& root) {
  TrainOptions o;
  const auto t = root.GetTable("train");
  if (!t) {
    o.Validate();
    return o;
  }
  constexpr int kMaxInt = std::numeric_limits<int>::max();
  o.algorithm = t->GetString("algorithm", o.algorithm);
  o.learner = t->GetString("learner", o.learner);
  o.total_steps = t->GetInt("total_steps", o.total_steps);
  o.num_envs = GetIntIn(*t, "num_envs", o.num_envs, 1, 65536);
  o.n_steps = GetIntIn(*t, "n_steps", o.n_steps, 1, 1000000);
  o.gamma = t->GetDouble("gamma", o.gamma);
  o.gae_lambda = t->GetDouble("gae_lambda", o.gae_lambda);
  o.learning_rate = t->GetDouble("learning_rate", o.learning_rate);
  o.adam_eps = t->GetDouble("adam_eps", o.adam_eps);
  o.warmup_updates = GetIntIn(*t, "warmup_updates", o.warmup_updates, 0, kMaxInt);
  o.lr_schedule = t->GetString("lr_schedule", o.lr_schedule);
  o.lr_final_fraction = t->GetDouble("lr_final_fraction", o.lr_final_fraction);
  o.ent_coef = t->GetDouble("ent_coef", o.ent_coef);
  o.vf_coef = t->GetDouble("vf_coef", o.vf_coef);
  o.max_grad_norm = t->GetDouble("max_grad_norm", o.max_grad_norm);
  o.normalize_advantages = t->GetBool("normalize_advantages", o.normalize_advantages);
  o.ppo_epochs = GetIntIn(*t, "ppo_epochs", o.ppo_epochs, 1, 100000);
  o.minibatches = GetIntIn(*t, "minibatches", o.minibatches, 1, kMaxInt);
  o.clip_range = t->GetDouble("clip_range", o.clip_range);
  o.clip_range_vf = t->GetDouble("clip_range_vf", o.clip_range_vf);
  o.target_kl = t->GetDouble("target_kl", o.target_kl);
  const int64_t seed = t->GetInt("seed", static_cast<int64_t>(o.seed));
  if (seed < 0) t->Fail("seed", "value " + Str(seed) + " must be >= 0");
  o.seed = static_cast<uint64_t>(seed);
  o.threads = GetIntIn(*t, "threads", o.threads, 1, 1024);
  o.checkpoint_every_updates =
      GetIntIn(*t, "checkpoint_every_updates", o.checkpoint_every_updates, 0, kMaxInt);
  o.keep_checkpoints = GetIntIn(*t, "keep_checkpoints", o.keep_checkpoints, 1, kMaxInt);
  o.eval_every_updates = GetIntIn(*t, "eval_every_updates", o.eval_every_updates, 0, kMaxInt);
  o.eval_episodes = GetIntIn(*t, "eval_episodes", o.eval_episodes, 1, 65536);
  o.eval_max_steps = t->GetInt("eval_max_steps", o.eval_max_steps);
  o.log_every_updates = GetIntIn(*t, "log_every_updates", o.log_every_updates, 1, kMaxInt);
  o.dist_timeout_s = t->GetDouble("dist_timeout_s", o.dist_timeout_s);
  o.dist_rendezvous_timeout_s =
      t->GetDouble("dist_rendezvous_timeout_s", o.dist_rendezvous_timeout_s);
  ValidateTrain(o, TableFail(*t));
  return o;
}

OutputOptions OutputOptions::FromConfig(const io::ConfigTable& root) {
  OutputOptions o;
  const auto t = root.GetTable("output");
  if (!t) return o;
  o.run_dir = t->GetString("run_dir", o.run_dir);
  ValidateOutput(o, TableFail(*t));
  return o;
}

double LearningRateAt(const TrainOptions& o, int64_t update, int world_size) {
  const double base = o.learning_rate;
  if (update < o.warmup_updates)
    return base * static_cast<double>(update + 1) / static_cast<double>(o.warmup_updates);
  if (o.lr_schedule == "constant") return base;
  const double final_lr = base * o.lr_final_fraction;
  // Progress through the decay phase: 0 at the first post-warm-up update, (D-1)/D at the last
  // of the D decay updates (as CleanRL's annealing: no update is spent at the final rate, which
  // may be 0); the final rate is where the schedule would be one update later.
  const int64_t decay_updates = o.total_updates(world_size) - o.warmup_updates;
  if (decay_updates <= 0) return base;
  double p = static_cast<double>(update - o.warmup_updates) / static_cast<double>(decay_updates);
  p = std::min(1.0, std::max(0.0, p));
  if (o.lr_schedule == "linear") return base + (final_lr - base) * p;
  const double kPi = 3.14159265358979323846;
  return final_lr + 0.5 * (base - final_lr) * (1.0 + std::cos(kPi * p));  // cosine
}

}  // namespace vsl::agents
