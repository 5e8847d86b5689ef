#include "agents/trainer.h"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Parallel.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

#include "agents/a2c.h"
#include "agents/checkpoint.h"
#include "agents/policy.h"
#include "agents/ppo.h"
#include "agents/rollout_buffer.h"
#include "src/io/atomic_file.h"
#include "src/model/input_error.h"

namespace vsl::agents {
namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------
// Stop flag
namespace {
volatile std::sig_atomic_t g_stop_requested = 0;

// Internal linkage (no extern "C"): the symbol cannot clash with other translation units.
void OnTrainerStopSignal(int) { g_stop_requested = 1; }
}  // namespace

void InstallStopSignalHandlers() {
  struct sigaction sa;
  std::memset(&sa, 0, sizeof(sa));
  sa.sa_handler = OnTrainerStopSignal;
  sigemptyset(&sa.sa_mask);
  // SA_RESETHAND: the first signal asks for a clean stop, a second one kills as usual.
  sa.sa_flags = SA_RESETHAND;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}
void RequestStop() { g_stop_requested = 1; }
bool StopRequested() { return g_stop_requested != 0; }
void ClearStopRequest() { g_stop_requested = 0; }

TrainSetup TrainSetupFromConfig(const io::ConfigTable& root, const std::string& config_text) {
  TrainSetup s;
  s.train = TrainOptions::FromConfig(root);
  s.agent = PolicyOptions::FromConfig(root);
  s.output = OutputOptions::FromConfig(root);
  s.config_text = config_text;
  return s;
}

// ---------------------------------------------------------------------------------------
namespace {

constexpr const char* kMetricsHeader =
    "update,steps,episodes,mean_return,mean_throughput_veh_per_h,policy_loss,value_loss,"
    "entropy,approx_kl,clip_fraction,grad_norm,lr,steps_per_s,wall_s\n";
constexpr const char* kEvalHeader =
    "update,steps,episodes,mean_return,std_return,min_return,max_return,"
    "mean_throughput_veh_per_h\n";

// SplitMix64 (Steele et al. 2014): decorrelates the sampling generator's seed from the
// weight-init and env seeds that share train.seed.
uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::string Fmt(double v) {
  if (std::isnan(v)) return "nan";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

std::string Hms(double s) {
  if (!std::isfinite(s) || s < 0) return "--:--";
  const int64_t t = static_cast<int64_t>(s + 0.5);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof(buf), "%lld:%02lld:%02lld", static_cast<long long>(t / 3600),
                  static_cast<long long>((t / 60) % 60), static_cast<long long>(t % 60));
  else
    std::snprintf(buf, sizeof(buf), "%02lld:%02lld", static_cast<long long>(t / 60),
                  static_cast<long long>(t % 60));
  return buf;
}

// Keeps the header and the complete rows whose update (first field) <= max_update.
void TruncateCsv(const std::string& path, const char* header, int64_t max_update) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    io::WriteFileAtomic(path, header);
    return;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  std::string out = header;
  size_t pos = text.find('\n');
  if (pos == std::string::npos) {
    io::WriteFileAtomic(path, out);
    return;
  }
  ++pos;
  while (pos < text.size()) {
    const size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) break;  // a partial last row (crash mid-write) is dropped
    const std::string line = text.substr(pos, nl - pos);
    char* end = nullptr;
    const long long u = std::strtoll(line.c_str(), &end, 10);
    if (end != line.c_str() && u <= max_update) out += line + "\n";
    pos = nl + 1;
  }
  io::WriteFileAtomic(path, out);
}

bool SameArch(const PolicyArch& a, const PolicyArch& b) {
  return a.obs_dim == b.obs_dim && a.action_low == b.action_low &&
         a.action_high == b.action_high && a.options.hidden_sizes == b.options.hidden_sizes &&
         a.options.activation == b.options.activation &&
         a.options.shared_trunk == b.options.shared_trunk;
}

template <typename T>
void CopyOut(const torch::Tensor& t, std::vector<T>* v) {
  const torch::Tensor c = t.contiguous();
  v->resize(static_cast<size_t>(c.numel()));
  std::memcpy(v->data(), c.data_ptr(), v->size() * sizeof(T));
}

// Periodic checkpoints ckpt_<update>.pt of a run directory, sorted by update.
std::vector<std::pair<int64_t, fs::path>> PeriodicCheckpoints(const std::string& run_dir) {
  std::vector<std::pair<int64_t, fs::path>> ckpts;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(run_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("ckpt_", 0) != 0 || name.size() < 9 ||
        name.compare(name.size() - 3, 3, ".pt") != 0)
      continue;
    const std::string num = name.substr(5, name.size() - 8);
    if (num.empty() || num.find_first_not_of("0123456789") != std::string::npos) continue;
    ckpts.emplace_back(std::stoll(num), entry.path());
  }
  std::sort(ckpts.begin(), ckpts.end());
  return ckpts;
}

}  // namespace

// ---------------------------------------------------------------------------------------
struct Trainer::Impl {
  TrainSetup setup;
  VecEnvFactory make_env;
  std::unique_ptr<envs::VecEnv> env, eval_env;
  envs::EnvSpec spec;
  PolicyArch arch;
  ActorCritic policy{nullptr};
  std::unique_ptr<Algorithm> algo;
  at::Generator gen;
  std::unique_ptr<RolloutBuffer> buffer;
  TrainingState state;
  std::deque<double> recent;
  std::vector<float> obs;
  envs::StepResult step;
  std::function<void(int64_t)> update_callback;
  std::string last_checkpoint;
  std::ofstream metrics, eval_csv;
  bool tty = false;

  int N() const { return setup.train.num_envs; }
  int D() const { return spec.obs_dim; }
  std::string RunPath(const std::string& name) const {
    return (fs::path(setup.output.run_dir) / name).string();
  }

  void Build();
  TrainOutcome Run(bool resume);
  void StartNew();
  void ResumeFromLatest();
  double CollectRollout();
  struct EvalRow {
    double mean = 0, std = 0, min = 0, max = 0, throughput = 0;
  };
  EvalRow Evaluate();
  std::string Snapshot();
  void WriteCheckpointNow();
  void PruneCheckpoints();
  void Progress(const UpdateStats& s, double steps_per_s, double run_s, int64_t run_steps,
                bool last);
};

void Trainer::Impl::Build() {
  setup.train.Validate();
  setup.agent.Validate();
  setup.output.Validate();
  const TrainOptions& o = setup.train;
  // Intra-op threads: results are reproducible bit for bit for a fixed count.
  torch::set_num_threads(o.threads);
  env = make_env(o.num_envs, o.seed, o.threads);
  if (!env) throw std::runtime_error("vector env factory returned no env");
  if (env->num_envs() != o.num_envs)
    throw std::runtime_error("vector env has " + std::to_string(env->num_envs()) +
                             " envs, train.num_envs = " + std::to_string(o.num_envs));
  spec = env->spec();
  if (spec.obs_dim < 1) throw InputError("environment has obs_dim < 1");
  if (!(spec.action_high > spec.action_low))
    throw InputError("environment action bounds need action_high > action_low");
  if (o.eval_every_updates > 0) {
    eval_env = make_env(o.eval_episodes, o.seed + kEvalSeedOffset, o.threads);
    if (!eval_env || eval_env->num_envs() != o.eval_episodes ||
        eval_env->spec().obs_dim != spec.obs_dim)
      throw std::runtime_error("eval env does not match the training env");
  }
  arch.obs_dim = spec.obs_dim;
  arch.action_low = spec.action_low;
  arch.action_high = spec.action_high;
  arch.obs_positions_m = spec.obs_positions_m;
  arch.options = setup.agent;
  // Weight init draws from the default generator; seed it so a run is reproducible.
  torch::manual_seed(o.seed);
  policy = ActorCritic(spec.obs_dim, spec.action_low, spec.action_high, setup.agent);
  if (o.algorithm == "ppo")
    algo = std::make_unique<PPO>(policy, o);
  else
    algo = std::make_unique<A2C>(policy, o);
  gen = at::detail::createCPUGenerator(SplitMix64(o.seed));
  buffer = std::make_unique<RolloutBuffer>(o.n_steps, o.num_envs, spec.obs_dim);
  tty = setup.progress && ::isatty(STDOUT_FILENO);
}

void Trainer::Impl::StartNew() {
  const std::string& dir = setup.output.run_dir;
  std::error_code ec;
  if (fs::exists(dir, ec) &&
      (!LatestCheckpoint(dir).empty() || fs::exists(RunPath("metrics.csv"), ec)))
    throw InputError("key 'output.run_dir': '" + dir +
                     "' already holds a training run; continue it with --resume " + dir +
                     " or choose another output.run_dir");
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    throw InputError("key 'output.run_dir': cannot create '" + dir + "': " + ec.message());
  io::WriteFileAtomic(RunPath("config.toml"), setup.config_text);
  io::WriteFileAtomic(RunPath("metrics.csv"), kMetricsHeader);
  io::WriteFileAtomic(RunPath("eval.csv"), kEvalHeader);
  state = TrainingState();
  state.config_text = setup.config_text;
  state.ep_return.assign(N(), 0.0);
  state.ep_length.assign(N(), 0);
  recent.clear();
  env->Reset(setup.train.seed, &obs);
  if (obs.size() != static_cast<size_t>(N()) * D())
    throw std::runtime_error("VecEnv::Reset returned " + std::to_string(obs.size()) +
                             " values, expected num_envs * obs_dim");
}

void Trainer::Impl::ResumeFromLatest() {
  const std::string& dir = setup.output.run_dir;
  const std::string latest = LatestCheckpoint(dir);
  if (latest.empty()) throw InputError("--resume '" + dir + "': no ckpt_<update>.pt to resume");
  CheckpointReader reader(latest);
  if (!SameArch(reader.arch(), arch))
    throw InputError(latest + ": network or environment spec differs from the config");
  reader.LoadPolicy(*policy);
  reader.LoadOptimizer(algo->optimizer());
  state = reader.state();
  if (state.obs.size() != static_cast<size_t>(N()) * D() ||
      state.ep_return.size() != static_cast<size_t>(N()) ||
      state.ep_length.size() != static_cast<size_t>(N()))
    throw InputError(latest + ": checkpoint was written with another train.num_envs");
  if (!state.sample_rng_state.defined() || !state.default_rng_state.defined())
    throw InputError(latest + ": checkpoint lacks the RNG states");
  gen.set_state(state.sample_rng_state);
  {
    auto def = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(def.mutex());
    def.set_state(state.default_rng_state);
  }
  env->LoadState(state.env_state);
  obs = state.obs;
  recent.assign(state.recent_returns.begin(), state.recent_returns.end());
  TruncateCsv(RunPath("metrics.csv"), kMetricsHeader, state.update);
  TruncateCsv(RunPath("eval.csv"), kEvalHeader, state.update);
  last_checkpoint = latest;
}

double Trainer::Impl::CollectRollout() {
  const int n = N(), d = D();
  buffer->Clear();
  std::vector<float> actions, u, logp, values, final_values(n), masked_final(
                                                                  static_cast<size_t>(n) * d);
  double throughput_sum = 0.0;
  for (int t = 0; t < setup.train.n_steps; ++t) {
    const torch::Tensor obs_t = torch::from_blob(obs.data(), {n, d}, torch::kFloat32);
    policy->UpdateObsStats(obs_t);
    torch::NoGradGuard no_grad;
    const torch::Tensor obs_n = policy->NormalizeObs(obs_t).contiguous();
    const ActResult a = policy->Act(obs_n, gen);
    CopyOut(a.action, &actions);
    CopyOut(a.raw_action, &u);
    CopyOut(a.logp, &logp);
    CopyOut(a.value, &values);
    env->Step(actions, &step);
    if (step.obs.size() != obs.size() || step.reward.size() != static_cast<size_t>(n) ||
        step.terminated.size() != static_cast<size_t>(n) ||
        step.truncated.size() != static_cast<size_t>(n))
      throw std::runtime_error("VecEnv::Step returned arrays of the wrong size");
    bool any_truncated = false;
    for (int i = 0; i < n; ++i) any_truncated |= step.truncated[i] && !step.terminated[i];
    if (any_truncated) {
      if (step.final_obs.size() != obs.size())
        throw std::runtime_error("VecEnv::Step: final_obs missing for a truncated episode");
      // Rows of final_obs are only valid where an episode ended; zero the others.
      std::fill(masked_final.begin(), masked_final.end(), 0.0f);
      for (int i = 0; i < n; ++i)
        if (step.truncated[i])
          std::copy(step.final_obs.begin() + static_cast<size_t>(i) * d,
                    step.final_obs.begin() + static_cast<size_t>(i + 1) * d,
                    masked_final.begin() + static_cast<size_t>(i) * d);
      const torch::Tensor f = torch::from_blob(masked_final.data(), {n, d}, torch::kFloat32);
      CopyOut(policy->Value(policy->NormalizeObs(f)), &final_values);
    }
    // A step that is both terminated and truncated counts as terminated (no bootstrap).
    std::vector<uint8_t> trunc(step.truncated);
    for (int i = 0; i < n; ++i)
      if (step.terminated[i]) trunc[i] = 0;
    buffer->Add(obs_n.data_ptr<float>(), u.data(), logp.data(), values.data(),
                step.reward.data(), step.terminated.data(), trunc.data(),
                any_truncated ? final_values.data() : nullptr);
    for (int i = 0; i < n; ++i) {
      state.ep_return[i] += step.reward[i];
      state.ep_length[i] += 1;
      if (step.terminated[i] || step.truncated[i]) {
        recent.push_back(state.ep_return[i]);
        if (recent.size() > static_cast<size_t>(kRecentEpisodes)) recent.pop_front();
        ++state.episodes;
        state.ep_return[i] = 0.0;
        state.ep_length[i] = 0;
      }
      if (i < static_cast<int>(step.info.size())) throughput_sum += step.info[i].throughput_veh_per_h;
    }
    state.steps += n;
    obs = step.obs;
  }
  // Bootstrap after the last step with V(s_T) (normalized with the current statistics).
  torch::NoGradGuard no_grad;
  const torch::Tensor obs_t = torch::from_blob(obs.data(), {n, d}, torch::kFloat32);
  std::vector<float> last_values;
  CopyOut(policy->Value(policy->NormalizeObs(obs_t)), &last_values);
  buffer->ComputeReturnsAndAdvantages(last_values.data(), setup.train.gamma,
                                      setup.train.gae_lambda);
  return throughput_sum / (static_cast<double>(n) * setup.train.n_steps);
}

Trainer::Impl::EvalRow Trainer::Impl::Evaluate() {
  const int e = eval_env->num_envs(), d = D();
  std::vector<float> eobs;
  eval_env->Reset(setup.train.seed + kEvalSeedOffset, &eobs);
  std::vector<double> ret(e, 0.0);
  std::vector<uint8_t> done(e, 0);
  int remaining = e;
  double throughput = 0.0;
  int64_t throughput_n = 0;
  std::vector<float> actions;
  envs::StepResult r;
  torch::NoGradGuard no_grad;
  for (int64_t t = 0; t < setup.train.eval_max_steps && remaining > 0; ++t) {
    const torch::Tensor o = torch::from_blob(eobs.data(), {e, d}, torch::kFloat32);
    CopyOut(policy->DeterministicAction(policy->NormalizeObs(o)), &actions);
    eval_env->Step(actions, &r);
    for (int i = 0; i < e; ++i) {
      if (done[i]) continue;
      ret[i] += r.reward[i];
      if (i < static_cast<int>(r.info.size())) {
        throughput += r.info[i].throughput_veh_per_h;
        ++throughput_n;
      }
      if (r.terminated[i] || r.truncated[i]) {
        done[i] = 1;
        --remaining;
      }
    }
    eobs = r.obs;
  }
  EvalRow row;
  row.min = *std::min_element(ret.begin(), ret.end());
  row.max = *std::max_element(ret.begin(), ret.end());
  double s = 0, s2 = 0;
  for (double v : ret) s += v;
  row.mean = s / e;
  for (double v : ret) s2 += (v - row.mean) * (v - row.mean);
  row.std = std::sqrt(s2 / e);
  row.throughput = throughput_n > 0 ? throughput / throughput_n : 0.0;
  return row;
}

std::string Trainer::Impl::Snapshot() {
  state.sample_rng_state = gen.get_state();
  {
    auto def = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(def.mutex());
    state.default_rng_state = def.get_state();
  }
  state.env_state = env->SaveState();
  state.obs = obs;
  state.recent_returns.assign(recent.begin(), recent.end());
  state.config_text = setup.config_text;
  return SerializeCheckpoint(arch, *policy, &algo->optimizer(), state);
}

void Trainer::Impl::WriteCheckpointNow() {
  const std::string path = RunPath("ckpt_" + std::to_string(state.update) + ".pt");
  io::WriteFileAtomic(path, Snapshot());
  last_checkpoint = path;
  PruneCheckpoints();
}

void Trainer::Impl::PruneCheckpoints() {
  const auto ckpts = PeriodicCheckpoints(setup.output.run_dir);
  const size_t keep = static_cast<size_t>(setup.train.keep_checkpoints);
  std::error_code ec;
  for (size_t k = 0; k + keep < ckpts.size(); ++k) fs::remove(ckpts[k].second, ec);
}

void Trainer::Impl::Progress(const UpdateStats& s, double steps_per_s, double run_s,
                             int64_t run_steps, bool last) {
  if (!setup.progress) return;
  const TrainOptions& o = setup.train;
  const int64_t total_updates = o.total_updates();
  const double rate = run_s > 0 ? run_steps / run_s : 0.0;
  const int64_t total_steps = total_updates * o.batch_size();
  const double eta = rate > 0 ? (total_steps - state.steps) / rate : NAN;
  const double mean_ret =
      recent.empty() ? NAN
                     : std::accumulate(recent.begin(), recent.end(), 0.0) / recent.size();
  char line[256];
  std::snprintf(line, sizeof(line),
                "update %lld/%lld | steps %lld (%.1f%%) | %.0f steps/s | ETA %s | return %s",
                static_cast<long long>(state.update), static_cast<long long>(total_updates),
                static_cast<long long>(state.steps), 100.0 * state.steps / total_steps,
                steps_per_s, Hms(eta).c_str(), Fmt(mean_ret).c_str());
  if (tty) {
    std::printf("\r%-100s", line);
    if (last) std::printf("\n");
    std::fflush(stdout);
  } else if (last || state.update % o.log_every_updates == 0) {
    std::printf("%s | loss pi %.4g v %.4g | kl %.3g\n", line, s.policy_loss, s.value_loss,
                s.approx_kl);
    std::fflush(stdout);
  }
}

TrainOutcome Trainer::Impl::Run(bool resume) {
  if (resume)
    ResumeFromLatest();
  else
    StartNew();
  metrics.open(RunPath("metrics.csv"), std::ios::app | std::ios::binary);
  eval_csv.open(RunPath("eval.csv"), std::ios::app | std::ios::binary);
  if (!metrics || !eval_csv) throw std::runtime_error("cannot append to the run's CSV files");

  const TrainOptions& o = setup.train;
  const int64_t total_updates = o.total_updates();
  const auto run_start = std::chrono::steady_clock::now();
  const int64_t run_start_steps = state.steps;
  TrainOutcome out;
  auto finish = [&](TrainStatus st, const std::string& msg) {
    out.status = st;
    out.updates = state.update;
    out.steps = state.steps;
    out.episodes = state.episodes;
    out.last_checkpoint = last_checkpoint;
    out.message = msg;
    metrics.close();
    eval_csv.close();
    return out;
  };
  if (state.update >= total_updates)
    return finish(TrainStatus::kCompleted, "run already complete (" +
                                               std::to_string(state.update) + " updates)");
  while (state.update < total_updates) {
    if (StopRequested()) {
      WriteCheckpointNow();
      if (tty) std::printf("\n");
      return finish(TrainStatus::kInterrupted,
                    "stopped at update " + std::to_string(state.update) +
                        "; checkpoint " + last_checkpoint + "; continue with vsl train --resume " +
                        setup.output.run_dir);
    }
    const auto t0 = std::chrono::steady_clock::now();
    const double lr = LearningRateAt(o, state.update);
    const double throughput = CollectRollout();
    const UpdateStats stats = algo->Update(*buffer, lr, gen);
    ++state.update;
    if (!stats.finite || !AllFinite(*policy)) {
      std::ostringstream msg;
      msg << "training diverged at update " << state.update << ": non-finite "
          << (!stats.finite ? "loss or gradient" : "parameters") << " (policy_loss "
          << Fmt(stats.policy_loss) << ", value_loss " << Fmt(stats.value_loss)
          << "); no checkpoint written after the last good one: "
          << (last_checkpoint.empty() ? std::string("(none)") : last_checkpoint);
      if (tty) std::printf("\n");
      return finish(TrainStatus::kDiverged, msg.str());
    }
    const double dt =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.wall_s += dt;
    const double steps_per_s = dt > 0 ? o.batch_size() / dt : 0.0;
    const double mean_ret =
        recent.empty() ? NAN
                       : std::accumulate(recent.begin(), recent.end(), 0.0) / recent.size();
    metrics << state.update << ',' << state.steps << ',' << state.episodes << ','
            << Fmt(mean_ret) << ',' << Fmt(throughput) << ',' << Fmt(stats.policy_loss) << ','
            << Fmt(stats.value_loss) << ',' << Fmt(stats.entropy) << ','
            << Fmt(stats.approx_kl) << ',' << Fmt(stats.clip_fraction) << ','
            << Fmt(stats.grad_norm) << ',' << Fmt(lr) << ',' << Fmt(steps_per_s) << ','
            << Fmt(state.wall_s) << '\n';
    metrics.flush();
    // Appends are crash-safe: a row cut short by a crash is dropped on --resume
    // (TruncateCsv), and a failed write (disk full) stops the run instead of losing rows.
    if (!metrics) throw std::runtime_error(RunPath("metrics.csv") + ": write failed (disk full?)");

    const bool last = state.update == total_updates;
    bool new_best = false;
    if (eval_env && (state.update % o.eval_every_updates == 0 || last)) {
      const EvalRow e = Evaluate();
      eval_csv << state.update << ',' << state.steps << ',' << o.eval_episodes << ','
               << Fmt(e.mean) << ',' << Fmt(e.std) << ',' << Fmt(e.min) << ',' << Fmt(e.max)
               << ',' << Fmt(e.throughput) << '\n';
      eval_csv.flush();
      if (!eval_csv) throw std::runtime_error(RunPath("eval.csv") + ": write failed (disk full?)");
      if (e.mean > state.best_eval_return) {
        state.best_eval_return = e.mean;
        state.best_update = state.update;
        new_best = true;
      }
    }
    const bool periodic =
        o.checkpoint_every_updates > 0 && state.update % o.checkpoint_every_updates == 0;
    if (periodic || last || new_best) {
      const std::string bytes = Snapshot();
      if (periodic || last) {
        const std::string path = RunPath("ckpt_" + std::to_string(state.update) + ".pt");
        io::WriteFileAtomic(path, bytes);
        last_checkpoint = path;
        PruneCheckpoints();
      }
      if (new_best) io::WriteFileAtomic(RunPath("best.pt"), bytes);
    }
    const double run_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
    Progress(stats, steps_per_s, run_s, state.steps - run_start_steps, last);
    if (update_callback) update_callback(state.update);
  }
  return finish(TrainStatus::kCompleted,
                "training complete: " + std::to_string(state.update) + " updates, " +
                    std::to_string(state.steps) + " steps; checkpoint " + last_checkpoint);
}

// ---------------------------------------------------------------------------------------
Trainer::Trainer(TrainSetup setup, VecEnvFactory make_env) : impl_(std::make_unique<Impl>()) {
  impl_->setup = std::move(setup);
  impl_->make_env = std::move(make_env);
  impl_->Build();
}

Trainer::~Trainer() = default;

TrainOutcome Trainer::Run(bool resume) { return impl_->Run(resume); }

void Trainer::set_update_callback(std::function<void(int64_t)> cb) {
  impl_->update_callback = std::move(cb);
}

std::string Trainer::LatestCheckpoint(const std::string& run_dir) {
  const auto ckpts = PeriodicCheckpoints(run_dir);
  return ckpts.empty() ? std::string() : ckpts.back().second.string();
}

}  // namespace vsl::agents
