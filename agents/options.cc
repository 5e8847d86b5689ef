#include "agents/options.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>
#include <vector>

#include "src/io/config_fields.h"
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
  if (o.log_std_schedule != "learned" && o.log_std_schedule != "linear")
    fail("log_std_schedule", "'" + o.log_std_schedule + "' is not one of \"learned\", \"linear\"");
  if (!(o.log_std_final >= -20.0 && o.log_std_final <= 2.0))
    fail("log_std_final", "value " + Str(o.log_std_final) + " out of range [-20, 2]");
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

// GetIntIn as a key list's reader (f.Parsed).
template <int kLo, int kHi>
int IntIn(const io::ConfigTable& t, const char* key, int def) {
  return GetIntIn(t, key, def, kLo, kHi);
}
constexpr int kMaxInt = std::numeric_limits<int>::max();

std::vector<int> ReadHiddenSizes(const io::ConfigTable& t, const char* key,
                                 std::vector<int> sizes) {
  if (!t.Has(key)) return sizes;
  sizes.clear();
  for (double h : t.GetDoubleArray(key)) {
    if (h != std::floor(h) || h < 1 || h > 65536)
      t.Fail(key, "layer width " + Str(h) + " is not an integer in [1, 65536]");
    sizes.push_back(static_cast<int>(h));
  }
  return sizes;
}

uint64_t ReadSeed(const io::ConfigTable& t, const char* key, uint64_t def) {
  const int64_t seed = t.GetInt(key, static_cast<int64_t>(def));
  if (seed < 0) t.Fail(key, "value " + Str(seed) + " must be >= 0");
  return static_cast<uint64_t>(seed);
}

// The keys of [agent], [train] and [output], bound to their fields
// (src/io/config_fields.h); the bounds are ValidatePolicy / ValidateTrain / ValidateOutput
// (the integers' ranges are checked where they are read, the TOML integer being 64-bit).
struct PolicyKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f.Parsed("hidden_sizes", o.hidden_sizes, ReadHiddenSizes);
    f("activation", o.activation);
    f("shared_trunk", o.shared_trunk);
    f("log_std_init", o.log_std_init);
    f("obs_clip", o.obs_clip);
    f("obs_norm", o.obs_norm);
  }
};

struct TrainKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("algorithm", o.algorithm);
    f("learner", o.learner);
    f("total_steps", o.total_steps);
    f.Parsed("num_envs", o.num_envs, IntIn<1, 65536>);
    f.Parsed("n_steps", o.n_steps, IntIn<1, 1000000>);
    f("gamma", o.gamma);
    f("gae_lambda", o.gae_lambda);
    f("learning_rate", o.learning_rate);
    f("adam_eps", o.adam_eps);
    f.Parsed("warmup_updates", o.warmup_updates, IntIn<0, kMaxInt>);
    f("lr_schedule", o.lr_schedule);
    f("lr_final_fraction", o.lr_final_fraction);
    f("ent_coef", o.ent_coef);
    f("log_std_schedule", o.log_std_schedule);
    f("log_std_final", o.log_std_final);
    f("vf_coef", o.vf_coef);
    f("max_grad_norm", o.max_grad_norm);
    f("normalize_advantages", o.normalize_advantages);
    f.Parsed("ppo_epochs", o.ppo_epochs, IntIn<1, 100000>);
    f.Parsed("minibatches", o.minibatches, IntIn<1, kMaxInt>);
    f("clip_range", o.clip_range);
    f("clip_range_vf", o.clip_range_vf);
    f("target_kl", o.target_kl);
    f.Parsed("seed", o.seed, ReadSeed);
    f.Parsed("threads", o.threads, IntIn<1, 1024>);
    f.Parsed("checkpoint_every_updates", o.checkpoint_every_updates, IntIn<0, kMaxInt>);
    f.Parsed("keep_checkpoints", o.keep_checkpoints, IntIn<1, kMaxInt>);
    f.Parsed("eval_every_updates", o.eval_every_updates, IntIn<0, kMaxInt>);
    f.Parsed("eval_episodes", o.eval_episodes, IntIn<1, 65536>);
    f("eval_max_steps", o.eval_max_steps);
    f.Parsed("log_every_updates", o.log_every_updates, IntIn<1, kMaxInt>);
    f("dist_timeout_s", o.dist_timeout_s);
    f("dist_rendezvous_timeout_s", o.dist_rendezvous_timeout_s);
  }
};

struct OutputKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("run_dir", o.run_dir);
  }
};

}  // namespace

void PolicyOptions::Validate() const { ValidatePolicy(*this, PlainFail("agent")); }
void TrainOptions::Validate() const { ValidateTrain(*this, PlainFail("train")); }
void OutputOptions::Validate() const { ValidateOutput(*this, PlainFail("output")); }

PolicyOptions PolicyOptions::FromConfig(const io::ConfigTable& root) {
  PolicyOptions o;
  const auto t = root.GetTable("agent");
  if (!t) return o;
  io::ReadFields(*t, o, PolicyKeys{});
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
  io::ReadFields(*t, o, TrainKeys{});
  ValidateTrain(o, TableFail(*t));
  return o;
}

OutputOptions OutputOptions::FromConfig(const io::ConfigTable& root) {
  OutputOptions o;
  const auto t = root.GetTable("output");
  if (!t) return o;
  io::ReadFields(*t, o, OutputKeys{});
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

double LogStdAt(const TrainOptions& o, double log_std_init, int64_t update, int world_size) {
  const int64_t last = o.total_updates(world_size) - 1;
  if (last <= 0) return log_std_init;
  double p = static_cast<double>(update) / static_cast<double>(last);
  p = std::min(1.0, std::max(0.0, p));
  return log_std_init + (o.log_std_final - log_std_init) * p;
}

}  // namespace vsl::agents
