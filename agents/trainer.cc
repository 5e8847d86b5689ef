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
#include <fstream>
#include <numeric>
#include <sstream>
#include <tuple>
#include <utility>

#include "agents/a2c.h"
#include "agents/archive.h"
#include "agents/checkpoint.h"
#include "agents/communicator.h"
#include "agents/flat_learner.h"
#include "agents/policy.h"
#include "agents/ppo.h"
#include "agents/rollout_buffer.h"
#include "agents/run_dir.h"
#include "src/util/input_error.h"
#include "src/util/random.h"

namespace vsl::agents {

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

bool SameArch(const PolicyArch& a, const PolicyArch& b) {
  return a.obs_dim == b.obs_dim && a.action_low == b.action_low && a.action_high == b.action_high &&
         a.options.hidden_sizes == b.options.hidden_sizes &&
         a.options.activation == b.options.activation &&
         a.options.shared_trunk == b.options.shared_trunk;
}

template <typename T>
void CopyOut(const torch::Tensor& t, std::vector<T>* v) {
  const torch::Tensor c = t.contiguous();
  v->resize(static_cast<size_t>(c.numel()));
  std::memcpy(v->data(), c.data_ptr(), v->size() * sizeof(T));
}

// FNV-1a (64 bit), continued from h: digests the ranks compare (config text, parameters).
constexpr uint64_t kFnvOffset = 1469598103934665603ull;
uint64_t Fnv1a(const void* data, size_t n, uint64_t h = kFnvOffset) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t k = 0; k < n; ++k) h = (h ^ p[k]) * 1099511628211ull;
  return h;
}

// Rank r's evaluation episodes: count and first global index (the first ranks take one more).
std::pair<int, int> EvalShare(int episodes, int world, int rank) {
  const int base = episodes / world, extra = episodes % world;
  return {base + (rank < extra ? 1 : 0), rank * base + std::min(rank, extra)};
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot read checkpoint");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

// ---------------------------------------------------------------------------------------
struct Trainer::Impl {
  TrainSetup setup;
  VecEnvFactory make_env;
  std::unique_ptr<Communicator> comm;
  int rank = 0, world = 1;
  std::unique_ptr<envs::VecEnv> env, eval_env;
  int eval_count = 0, eval_offset = 0;  // this rank's evaluation episodes
  envs::EnvSpec spec;
  PolicyArch arch;
  ActorCritic policy{nullptr};
  std::unique_ptr<Algorithm> algo;
  // With the flat learner the rollouts, bootstraps and evaluations run its forward too (issue
  // 29: the same bits on every CPU); one per batch size (E envs, the evaluation's envs).
  std::unique_ptr<FlatPpoLearner> flat_rollout, flat_eval;
  at::Generator gen;
  std::unique_ptr<RolloutBuffer> buffer;
  // Global over the G = world * E envs of all ranks (obs, ep_return, ep_length): every rank
  // holds the same copy, as one process of G envs would.
  TrainingState state;
  std::deque<double> recent;
  std::vector<float> obs;  // this rank's E envs
  envs::StepResult step;
  std::function<void(int64_t)> update_callback;
  std::string last_checkpoint;
  RunDirectory run{"", "", true};
  bool tty = false;

  int E() const { return setup.train.num_envs; }
  int G() const { return world * E(); }
  int D() const { return spec.obs_dim; }
  // Rank r's env i is global env r * E + i, seeded train.seed + r * E + i (vec_env.h).
  uint64_t EnvSeed() const { return setup.train.seed + static_cast<uint64_t>(rank) * E(); }

  void Build();
  void CheckRanksAgree();
  TrainOutcome Run(bool resume);
  void StartNew();
  void ResumeFromLatest();
  double CollectRollout();
  // V(s) of n raw observations into *out: the flat forward when in use, else LibTorch's on
  // the tensor raw_t() returns.
  template <typename F>
  void FlatValue(const float* raw, int n, std::vector<float>* out, const F& raw_t) {
    if (flat_rollout == nullptr) {
      CopyOut(policy->Value(policy->NormalizeObs(raw_t())), out);
      return;
    }
    flat_value_obs.resize(static_cast<size_t>(n) * D());
    flat_value_mu.resize(n);
    out->resize(n);
    FlatNormalizeObs(*policy->obs_rms(), setup.agent.obs_clip, raw, n, flat_value_obs.data());
    flat_rollout->Predict(flat_value_obs.data(), n, flat_value_mu.data(), out->data());
  }
  std::vector<float> flat_value_obs, flat_value_mu, flat_eval_obs;
  TrainProfile profile;  // this Run()'s time, by part (trainer.h)
  struct EvalRow {
    double mean = 0, std = 0, min = 0, max = 0, throughput = 0;
  };
  EvalRow Evaluate();
  std::string Snapshot();
  uint64_t Digest() const;
  void WriteCheckpointNow();
  bool AgreeToStop();
  void Progress(const UpdateStats& s, double steps_per_s, double run_s, int64_t run_steps,
                bool last);
  template <typename T>
  std::vector<T> Gather(const std::vector<T>& mine, torch::Dtype dtype) {
    if (world == 1) return mine;
    const torch::Tensor all = comm->AllGather(
        torch::from_blob(const_cast<T*>(mine.data()), {static_cast<int64_t>(mine.size())}, dtype));
    std::vector<T> out;
    CopyOut(all, &out);
    return out;
  }
};

void Trainer::Impl::Build() {
  setup.train.Validate();
  setup.agent.Validate();
  setup.output.Validate();
  const TrainOptions& o = setup.train;
  comm =
      Communicator::Connect(setup.dist, ConnectOptions{o.dist_timeout_s, o.rendezvous_timeout_s()});
  rank = comm->rank();
  world = comm->world_size();
  // Intra-op threads: results are reproducible bit for bit for a fixed count.
  torch::set_num_threads(o.threads);
  env = make_env(o.num_envs, EnvSeed(), o.threads);
  if (!env) throw std::runtime_error("vector env factory returned no env");
  if (env->num_envs() != o.num_envs)
    throw std::runtime_error("vector env has " + std::to_string(env->num_envs()) +
                             " envs, train.num_envs = " + std::to_string(o.num_envs));
  spec = env->spec();
  if (spec.obs_dim < 1) throw InputError("environment has obs_dim < 1");
  if (!(spec.action_high > spec.action_low))
    throw InputError("environment action bounds need action_high > action_low");
  CheckRanksAgree();
  if (o.eval_every_updates > 0) {
    std::tie(eval_count, eval_offset) = EvalShare(o.eval_episodes, world, rank);
    if (eval_count > 0) {
      eval_env = make_env(eval_count, o.seed + kEvalSeedOffset + eval_offset, o.threads);
      if (!eval_env || eval_env->num_envs() != eval_count ||
          eval_env->spec().obs_dim != spec.obs_dim)
        throw std::runtime_error("eval env does not match the training env");
    }
  }
  arch.obs_dim = spec.obs_dim;
  arch.action_low = spec.action_low;
  arch.action_high = spec.action_high;
  arch.obs_positions_m = spec.obs_positions_m;
  arch.options = setup.agent;
  // Weight init draws from the default generator; seed it so a run is reproducible (and every
  // rank starts from the same weights).
  torch::manual_seed(o.seed);
  policy = ActorCritic(spec.obs_dim, spec.action_low, spec.action_high, setup.agent);
  if (o.algorithm == "ppo")
    algo = std::make_unique<PPO>(policy, o);
  else
    algo = std::make_unique<A2C>(policy, o);
  algo->set_communicator(comm.get());
  if (o.learner == "flat" && FlatPpoLearner::Unsupported(*policy, o, world).empty()) {
    flat_rollout = std::make_unique<FlatPpoLearner>(policy, &algo->optimizer(), o);
    flat_eval = std::make_unique<FlatPpoLearner>(policy, &algo->optimizer(), o);
  }
  // One sampling generator, the same on every rank: it draws the action noise of all G envs
  // (each rank takes its rows) and the global minibatch permutations.
  gen = at::detail::createCPUGenerator(SplitMix64(o.seed));
  buffer = std::make_unique<RolloutBuffer>(o.n_steps, o.num_envs, spec.obs_dim);
  tty = setup.progress && rank == 0 && ::isatty(STDOUT_FILENO);
}

// Every rank must run the same training: same config, envs, batch layout and seed.
void Trainer::Impl::CheckRanksAgree() {
  if (world == 1) return;
  const TrainOptions& o = setup.train;
  const char* names[] = {"the config (its text)", "train.num_envs", "train.n_steps",
                         "train.minibatches",     "train.seed",     "the env's obs_dim"};
  const std::vector<int64_t> mine{
      static_cast<int64_t>(Fnv1a(setup.config_text.data(), setup.config_text.size())),
      o.num_envs,
      o.n_steps,
      o.minibatches,
      static_cast<int64_t>(o.seed),
      spec.obs_dim};
  const std::vector<int64_t> all = Gather(mine, torch::kInt64);
  const size_t k = mine.size();
  for (int r = 1; r < world; ++r)
    for (size_t j = 0; j < k; ++j)
      if (all[r * k + j] != all[j])
        throw InputError(
            "rank " + std::to_string(r) + " was started with another " + names[j] + " than rank 0" +
            (j > 0 ? " (" + std::to_string(all[r * k + j]) + " vs " + std::to_string(all[j]) + ")"
                   : std::string()) +
            ": every rank must run the same config");
}

void Trainer::Impl::StartNew() {
  comm->RootDecides([&] {
    run.CreateNew(setup.config_text, kMetricsHeader, kEvalHeader);
    return std::string();
  });
  state = TrainingState();
  state.config_text = setup.config_text;
  state.ep_return.assign(G(), 0.0);
  state.ep_length.assign(G(), 0);
  recent.clear();
  env->Reset(EnvSeed(), &obs);
  if (obs.size() != static_cast<size_t>(E()) * D())
    throw std::runtime_error("VecEnv::Reset returned " + std::to_string(obs.size()) +
                             " values, expected num_envs * obs_dim");
  state.obs = Gather(obs, torch::kFloat32);
}

void Trainer::Impl::ResumeFromLatest() {
  // Rank 0 reads the newest checkpoint and every rank parses the same bytes (the run
  // directory need not be visible from the other hosts).
  const std::string payload = comm->RootDecides([&] {
    const std::string latest = run.LatestForResume();
    return latest + '\n' + ReadBytes(latest);
  });
  const size_t nl = payload.find('\n');
  const std::string latest = payload.substr(0, nl);
  CheckpointReader reader(payload.substr(nl + 1), latest);
  if (!SameArch(reader.arch(), arch))
    throw InputError(latest + ": network or environment spec differs from the config");
  reader.LoadPolicy(*policy);
  reader.LoadOptimizer(algo->optimizer());
  state = reader.state();
  const int written = static_cast<int>(state.env_states.size());
  if (written != world)
    throw InputError(latest + ": checkpoint was written by a run of " + std::to_string(written) +
                     (written == 1 ? " rank" : " ranks") + "; resume it with " +
                     std::to_string(written) + " (vsl train --nproc " + std::to_string(written) +
                     ", or WORLD_SIZE=" + std::to_string(written) +
                     "): each rank's env state continues on the rank that saved it, so "
                     "another world size cannot continue the run exactly");
  if (state.obs.size() != static_cast<size_t>(G()) * D() ||
      state.ep_return.size() != static_cast<size_t>(G()) ||
      state.ep_length.size() != static_cast<size_t>(G()))
    throw InputError(latest + ": checkpoint was written with another train.num_envs");
  if (!state.sample_rng_state.defined() || !state.default_rng_state.defined())
    throw InputError(latest + ": checkpoint lacks the RNG states");
  gen.set_state(state.sample_rng_state);
  SetDefaultRngState(state.default_rng_state);
  env->LoadState(state.env_states[rank]);
  obs.assign(state.obs.begin() + static_cast<size_t>(rank) * E() * D(),
             state.obs.begin() + static_cast<size_t>(rank + 1) * E() * D());
  recent.assign(state.recent_returns.begin(), state.recent_returns.end());
  comm->RootDecides([&] {
    run.PrepareResume(kMetricsHeader, kEvalHeader, state.update);
    return std::string();
  });
  last_checkpoint = latest;
}

double Trainer::Impl::CollectRollout() {
  const int n = E(), d = D(), g = G();
  buffer->Clear();
  std::vector<float> actions, u, logp, values, final_values(n),
      masked_final(static_cast<size_t>(n) * d);
  // What every rank learns of every env after a step: obs, reward, terminated, truncated,
  // throughput and whether the env reported it (doubles hold the floats exactly).
  const int stride = d + 5;
  std::vector<double> packet(static_cast<size_t>(n) * stride);
  double throughput_sum = 0.0;
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point a) {
    return std::chrono::duration<double>(Clock::now() - a).count();
  };
  FlatPpoLearner* flat = flat_rollout.get();
  std::vector<float> flat_obs_n, flat_noise;
  if (flat != nullptr) {
    actions.resize(n);
    u.resize(n);
    logp.resize(n);
    values.resize(n);
    flat_obs_n.resize(static_cast<size_t>(n) * d);
  }
  // The action noise of all G envs (each rank takes its rows), the same stream whichever
  // learner runs (FlatNormalNoise: torch::randn's float kernel differs per CPU).
  flat_noise.resize(g);
  for (int t = 0; t < setup.train.n_steps; ++t) {
    auto t_part = Clock::now();
    torch::NoGradGuard no_grad;
    torch::Tensor obs_n;
    const float* obs_n_ptr;
    if (flat != nullptr) {
      // The same steps as below, by the flat learner's own arithmetic (flat_learner.h).
      if (setup.agent.obs_norm)
        FlatUpdateObsStats(policy->obs_rms().ptr().get(), state.obs.data(), g);
      FlatNormalizeObs(*policy->obs_rms(), setup.agent.obs_clip, obs.data(), n, flat_obs_n.data());
      FlatNormalNoise(gen, g, flat_noise.data());
      flat->Act(flat_obs_n.data(), flat_noise.data() + static_cast<size_t>(rank) * n, n, u.data(),
                actions.data(), logp.data(), values.data());
      obs_n_ptr = flat_obs_n.data();
    } else {
      // The normalizer sees the observations of all G envs, in global order.
      policy->UpdateObsStats(torch::from_blob(state.obs.data(), {g, d}, torch::kFloat32));
      const torch::Tensor obs_t = torch::from_blob(obs.data(), {n, d}, torch::kFloat32);
      obs_n = policy->NormalizeObs(obs_t).contiguous();
      FlatNormalNoise(gen, g, flat_noise.data());
      const torch::Tensor noise =
          torch::from_blob(flat_noise.data() + static_cast<size_t>(rank) * n, {n}, torch::kFloat32);
      const ActResult a = policy->Act(obs_n, noise);
      CopyOut(a.action, &actions);
      CopyOut(a.raw_action, &u);
      CopyOut(a.logp, &logp);
      CopyOut(a.value, &values);
      obs_n_ptr = obs_n.data_ptr<float>();
    }
    profile.rollout_policy_s += since(t_part);
    t_part = Clock::now();
    env->Step(actions, &step);
    profile.rollout_env_s += since(t_part);
    t_part = Clock::now();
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
      const auto t_value = Clock::now();
      FlatValue(masked_final.data(), n, &final_values, [&] { return f; });
      const double value_s = since(t_value);
      profile.rollout_policy_s += value_s;
      profile.rollout_buffer_s -= value_s;  // inside the buffer's span below: the policy's
    }
    // A step that is both terminated and truncated counts as terminated (no bootstrap).
    std::vector<uint8_t> trunc(step.truncated);
    for (int i = 0; i < n; ++i)
      if (step.terminated[i]) trunc[i] = 0;
    buffer->Add(obs_n_ptr, u.data(), logp.data(), values.data(), step.reward.data(),
                step.terminated.data(), trunc.data(),
                any_truncated ? final_values.data() : nullptr);
    for (int i = 0; i < n; ++i) {
      double* p = packet.data() + static_cast<size_t>(i) * stride;
      for (int k = 0; k < d; ++k) p[k] = step.obs[static_cast<size_t>(i) * d + k];
      p[d] = step.reward[i];
      p[d + 1] = step.terminated[i];
      p[d + 2] = step.truncated[i];
      const bool has_info = i < static_cast<int>(step.info.size());
      p[d + 3] = has_info ? step.info[i].throughput_veh_per_h : 0.0;
      p[d + 4] = has_info ? 1.0 : 0.0;
    }
    const std::vector<double> all = Gather(packet, torch::kFloat64);
    for (int i = 0; i < g; ++i) {
      const double* p = all.data() + static_cast<size_t>(i) * stride;
      for (int k = 0; k < d; ++k)
        state.obs[static_cast<size_t>(i) * d + k] = static_cast<float>(p[k]);
      state.ep_return[i] += p[d];
      state.ep_length[i] += 1;
      if (p[d + 1] != 0.0 || p[d + 2] != 0.0) {
        recent.push_back(state.ep_return[i]);
        if (recent.size() > static_cast<size_t>(kRecentEpisodes)) recent.pop_front();
        ++state.episodes;
        state.ep_return[i] = 0.0;
        state.ep_length[i] = 0;
      }
      if (p[d + 4] != 0.0) throughput_sum += p[d + 3];
    }
    state.steps += g;
    obs = step.obs;
    profile.rollout_buffer_s += since(t_part);
  }
  const auto t_gae = Clock::now();
  // Bootstrap after the last step with V(s_T) (normalized with the current statistics).
  torch::NoGradGuard no_grad;
  const torch::Tensor obs_t = torch::from_blob(obs.data(), {n, d}, torch::kFloat32);
  std::vector<float> last_values;
  FlatValue(obs.data(), n, &last_values, [&] { return obs_t; });
  buffer->ComputeReturnsAndAdvantages(last_values.data(), setup.train.gamma,
                                      setup.train.gae_lambda);
  profile.gae_s += since(t_gae);
  return throughput_sum / (static_cast<double>(g) * setup.train.n_steps);
}

// Each rank plays its share of the evaluation episodes; the returns are gathered in global
// order, so the row is the one a single process would write.
Trainer::Impl::EvalRow Trainer::Impl::Evaluate() {
  const int total = setup.train.eval_episodes;
  const int cmax = (total + world - 1) / world;
  std::vector<double> mine(static_cast<size_t>(cmax) + 2, 0.0);  // returns, sum, count
  if (eval_env) {
    const int e = eval_count, d = D();
    std::vector<float> eobs;
    eval_env->Reset(setup.train.seed + kEvalSeedOffset + eval_offset, &eobs);
    std::vector<double> ret(e, 0.0);
    std::vector<uint8_t> done(e, 0);
    int remaining = e;
    double throughput = 0.0;
    int64_t throughput_n = 0;
    std::vector<float> actions;
    envs::StepResult r;
    torch::NoGradGuard no_grad;
    for (int64_t t = 0; t < setup.train.eval_max_steps && remaining > 0; ++t) {
      if (flat_eval != nullptr) {
        flat_eval_obs.resize(static_cast<size_t>(e) * d);
        actions.resize(e);
        FlatNormalizeObs(*policy->obs_rms(), setup.agent.obs_clip, eobs.data(), e,
                         flat_eval_obs.data());
        flat_eval->DeterministicAction(flat_eval_obs.data(), e, actions.data());
      } else {
        const torch::Tensor o = torch::from_blob(eobs.data(), {e, d}, torch::kFloat32);
        CopyOut(policy->DeterministicAction(policy->NormalizeObs(o)), &actions);
      }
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
    std::copy(ret.begin(), ret.end(), mine.begin());
    mine[cmax] = throughput;
    mine[cmax + 1] = static_cast<double>(throughput_n);
  }
  const std::vector<double> all = Gather(mine, torch::kFloat64);
  std::vector<double> ret;
  double throughput = 0.0, throughput_n = 0.0;
  for (int q = 0; q < world; ++q) {
    const double* p = all.data() + static_cast<size_t>(q) * (cmax + 2);
    ret.insert(ret.end(), p, p + EvalShare(total, world, q).first);
    throughput += p[cmax];
    throughput_n += p[cmax + 1];
  }
  EvalRow row;
  row.min = *std::min_element(ret.begin(), ret.end());
  row.max = *std::max_element(ret.begin(), ret.end());
  double s = 0, s2 = 0;
  for (double v : ret) s += v;
  row.mean = s / total;
  for (double v : ret) s2 += (v - row.mean) * (v - row.mean);
  row.std = std::sqrt(s2 / total);
  row.throughput = throughput_n > 0 ? throughput / throughput_n : 0.0;
  return row;
}

uint64_t Trainer::Impl::Digest() const {
  uint64_t h = kFnvOffset;
  auto add = [&](const torch::Tensor& t) {
    const torch::Tensor c = t.contiguous();
    h = Fnv1a(c.data_ptr(), c.nbytes(), h);
  };
  for (const auto& p : policy->parameters()) add(p);
  for (const auto& b : policy->buffers()) add(b);
  return h;
}

// Collective: every rank hands in its env state (and its parameter digest, which must be rank
// 0's: the data-parallel invariant, checked before anything is written); rank 0 alone
// serializes ("" elsewhere).
std::string Trainer::Impl::Snapshot() {
  std::vector<std::string> env_states = comm->AllGatherBytes(env->SaveState());
  if (world > 1) {
    const std::vector<int64_t> d =
        Gather(std::vector<int64_t>{static_cast<int64_t>(Digest())}, torch::kInt64);
    for (int r = 1; r < world; ++r)
      if (d[r] != d[0])
        throw DistributedError(comm->Prefix() + "the parameters of rank " + std::to_string(r) +
                               " differ from rank 0's after update " +
                               std::to_string(state.update) +
                               " (a rank computed differently; no checkpoint written)");
  }
  if (!comm->root()) return std::string();
  state.sample_rng_state = gen.get_state();
  state.default_rng_state = DefaultRngState();
  state.env_states = std::move(env_states);
  state.recent_returns.assign(recent.begin(), recent.end());
  state.config_text = setup.config_text;
  return SerializeCheckpoint(arch, *policy, &algo->optimizer(), state);
}

void Trainer::Impl::WriteCheckpointNow() {
  last_checkpoint = run.WriteCheckpoint(state.update, Snapshot(), setup.train.keep_checkpoints);
}

// A stop signal may reach one rank only (kill -TERM of one pid): the ranks stop together.
bool Trainer::Impl::AgreeToStop() {
  if (world == 1) return StopRequested();
  torch::Tensor t = torch::full({1}, StopRequested() ? 1 : 0, torch::kInt64);
  comm->AllReduceSum(t);
  return t.item<int64_t>() > 0;
}

void Trainer::Impl::Progress(const UpdateStats& s, double steps_per_s, double run_s,
                             int64_t run_steps, bool last) {
  if (!setup.progress || rank != 0) return;
  const TrainOptions& o = setup.train;
  const int64_t total_updates = o.total_updates(world);
  const double rate = run_s > 0 ? run_steps / run_s : 0.0;
  const int64_t total_steps = total_updates * o.batch_size(world);
  const double eta = rate > 0 ? (total_steps - state.steps) / rate : NAN;
  const double mean_ret =
      recent.empty() ? NAN : std::accumulate(recent.begin(), recent.end(), 0.0) / recent.size();
  char line[256];
  std::snprintf(line, sizeof(line),
                "update %lld/%lld | steps %lld (%.1f%%) | %.0f steps/s | ETA %s | return %s",
                static_cast<long long>(state.update), static_cast<long long>(total_updates),
                static_cast<long long>(state.steps), 100.0 * state.steps / total_steps, steps_per_s,
                Hms(eta).c_str(), CsvNumber(mean_ret).c_str());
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
  run = RunDirectory(setup.output.run_dir, "output.run_dir", comm->root());
  if (resume)
    ResumeFromLatest();
  else
    StartNew();
  comm->RootDecides([&] {
    run.OpenCsv();
    return std::string();
  });

  const TrainOptions& o = setup.train;
  const int64_t total_updates = o.total_updates(world);
  const auto run_start = std::chrono::steady_clock::now();
  const int64_t run_start_steps = state.steps, run_start_update = state.update;
  TrainOutcome out;
  out.world_size = world;
  auto finish = [&](TrainStatus st, const std::string& msg) {
    out.status = st;
    out.updates = state.update;
    out.steps = state.steps;
    out.episodes = state.episodes;
    out.last_checkpoint = last_checkpoint;
    out.message = msg;
    out.wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
    out.allreduce_s = comm->timing("all-reduce").seconds;
    out.allgather_s = comm->timing("all-gather").seconds;
    profile.updates = state.update - run_start_update;
    profile.wall_s = out.wall_s;
    profile.other_s = out.wall_s - profile.rollout_env_s - profile.rollout_policy_s -
                      profile.rollout_buffer_s - profile.gae_s - profile.update_forward_s -
                      profile.update_backward_s - profile.update_optimizer_s - profile.evaluate_s -
                      profile.checkpoint_s;
    out.profile = profile;
    if (world > 1 && st != TrainStatus::kDiverged && state.update > run_start_update) {
      char buf[256];
      const double per = 1000.0 / static_cast<double>(state.update - run_start_update);
      std::snprintf(buf, sizeof(buf),
                    "; %d ranks: all-reduce %.2f ms/update, all-gather %.2f ms/update, "
                    "wall %.2f s",
                    world, out.allreduce_s * per, out.allgather_s * per, out.wall_s);
      out.message += buf;
    }
    run.CloseCsv();
    return out;
  };
  if (state.update >= total_updates)
    return finish(TrainStatus::kCompleted,
                  "run already complete (" + std::to_string(state.update) + " updates)");
  while (state.update < total_updates) {
    if (AgreeToStop()) {
      WriteCheckpointNow();
      comm->Barrier();
      if (tty) std::printf("\n");
      return finish(TrainStatus::kInterrupted,
                    "stopped at update " + std::to_string(state.update) + "; checkpoint " +
                        last_checkpoint + "; continue with vsl train --resume " +
                        setup.output.run_dir +
                        (world > 1 ? " on " + std::to_string(world) + " ranks" : std::string()));
    }
    const auto t0 = std::chrono::steady_clock::now();
    const double lr = LearningRateAt(o, state.update, world);
    if (o.log_std_schedule == "linear") {
      // Set before the rollout, from the update count alone, so a resumed run is exact.
      torch::NoGradGuard no_grad;
      policy->log_std().fill_(LogStdAt(o, setup.agent.log_std_init, state.update, world));
    }
    const double throughput = CollectRollout();
    const auto t_update = std::chrono::steady_clock::now();
    const UpdateStats stats = algo->Update(*buffer, lr, gen);
    const double update_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_update).count();
    profile.update_backward_s += stats.backward_s;
    profile.update_optimizer_s += stats.optimizer_s;
    profile.update_forward_s += update_s - stats.backward_s - stats.optimizer_s;
    ++state.update;
    // Both tests read values that are the same on every rank (summed losses and gradients,
    // identical parameters), so the ranks stop together.
    if (!stats.finite || !AllFinite(*policy)) {
      std::ostringstream msg;
      msg << "training diverged at update " << state.update << ": non-finite "
          << (!stats.finite ? "loss or gradient" : "parameters") << " (policy_loss "
          << CsvNumber(stats.policy_loss) << ", value_loss " << CsvNumber(stats.value_loss)
          << "); no checkpoint written after the last good one: "
          << (last_checkpoint.empty() ? std::string("(none)") : last_checkpoint);
      if (tty) std::printf("\n");
      return finish(TrainStatus::kDiverged, msg.str());
    }
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.wall_s += dt;
    const double steps_per_s = dt > 0 ? o.batch_size(world) / dt : 0.0;
    const double mean_ret =
        recent.empty() ? NAN : std::accumulate(recent.begin(), recent.end(), 0.0) / recent.size();
    run.AppendMetrics(std::to_string(state.update) + ',' + std::to_string(state.steps) + ',' +
                      std::to_string(state.episodes) + ',' + CsvNumber(mean_ret) + ',' +
                      CsvNumber(throughput) + ',' + CsvNumber(stats.policy_loss) + ',' +
                      CsvNumber(stats.value_loss) + ',' + CsvNumber(stats.entropy) + ',' +
                      CsvNumber(stats.approx_kl) + ',' + CsvNumber(stats.clip_fraction) + ',' +
                      CsvNumber(stats.grad_norm) + ',' + CsvNumber(lr) + ',' +
                      CsvNumber(steps_per_s) + ',' + CsvNumber(state.wall_s));

    const bool last = state.update == total_updates;
    bool new_best = false;
    const auto t_eval = std::chrono::steady_clock::now();
    if (o.eval_every_updates > 0 && (state.update % o.eval_every_updates == 0 || last)) {
      const EvalRow e = Evaluate();
      run.AppendEval(std::to_string(state.update) + ',' + std::to_string(state.steps) + ',' +
                     std::to_string(o.eval_episodes) + ',' + CsvNumber(e.mean) + ',' +
                     CsvNumber(e.std) + ',' + CsvNumber(e.min) + ',' + CsvNumber(e.max) + ',' +
                     CsvNumber(e.throughput));
      if (e.mean > state.best_eval_return) {
        state.best_eval_return = e.mean;
        state.best_update = state.update;
        new_best = true;
      }
    }
    const auto t_checkpoint = std::chrono::steady_clock::now();
    profile.evaluate_s += std::chrono::duration<double>(t_checkpoint - t_eval).count();
    const bool periodic =
        o.checkpoint_every_updates > 0 && state.update % o.checkpoint_every_updates == 0;
    if (periodic || last || new_best) {
      const std::string bytes = Snapshot();
      if (periodic || last)
        last_checkpoint = run.WriteCheckpoint(state.update, bytes, o.keep_checkpoints);
      if (new_best) run.WriteBest(bytes);
    }
    profile.checkpoint_s +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_checkpoint).count();
    const double run_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
    Progress(stats, steps_per_s, run_s, state.steps - run_start_steps, last);
    if (update_callback) update_callback(state.update);
  }
  comm->Barrier();  // the ranks leave together (rank 0 may host the rendezvous store)
  return finish(TrainStatus::kCompleted, "training complete: " + std::to_string(state.update) +
                                             " updates, " + std::to_string(state.steps) +
                                             " steps; checkpoint " + last_checkpoint);
}

std::string TrainProfile::Format() const {
  const std::pair<const char*, double> parts[] = {{"rollout_env", rollout_env_s},
                                                  {"rollout_policy", rollout_policy_s},
                                                  {"rollout_buffer", rollout_buffer_s},
                                                  {"gae", gae_s},
                                                  {"update_forward", update_forward_s},
                                                  {"update_backward", update_backward_s},
                                                  {"update_optimizer", update_optimizer_s},
                                                  {"evaluate", evaluate_s},
                                                  {"checkpoint", checkpoint_s},
                                                  {"other", other_s}};
  std::string out;
  char line[160];
  std::snprintf(line, sizeof line, "profile_updates=%lld\nprofile_wall_s=%.6g\n",
                static_cast<long long>(updates), wall_s);
  out += line;
  for (const auto& [name, s] : parts) {
    std::snprintf(line, sizeof line, "profile_%s_s=%.6g\nprofile_%s_pct=%.4g\n", name, s, name,
                  wall_s > 0.0 ? 100.0 * s / wall_s : 0.0);
    out += line;
  }
  std::snprintf(line, sizeof line, "# %-18s %10s %7s %12s\n", "part", "s", "%", "ms/update");
  out += line;
  for (const auto& [name, s] : parts) {
    std::snprintf(line, sizeof line, "# %-18s %10.3f %7.1f %12.3f\n", name, s,
                  wall_s > 0.0 ? 100.0 * s / wall_s : 0.0,
                  updates > 0 ? 1000.0 * s / static_cast<double>(updates) : 0.0);
    out += line;
  }
  return out;
}

// ---------------------------------------------------------------------------------------
namespace {
// Rethrows the current exception with the rank in front of its message, after publishing it
// for the other ranks' diagnosis (a DistributedError already names the ranks and is out).
[[noreturn]] void RethrowForRank(Communicator* comm) {
  try {
    throw;
  } catch (const DistributedError&) {
    throw;
  } catch (const InputError& e) {
    if (comm == nullptr || comm->world_size() == 1) throw;
    comm->PublishFailure(comm->Prefix() + e.what(), true);
    throw InputError(comm->Prefix() + e.what());
  } catch (const std::exception& e) {
    if (comm == nullptr || comm->world_size() == 1) throw;
    comm->PublishFailure(comm->Prefix() + e.what(), true);
    throw std::runtime_error(comm->Prefix() + e.what());
  }
}
}  // namespace

Trainer::Trainer(TrainSetup setup, VecEnvFactory make_env) : impl_(std::make_unique<Impl>()) {
  impl_->setup = std::move(setup);
  impl_->make_env = std::move(make_env);
  try {
    impl_->Build();
  } catch (...) {
    RethrowForRank(impl_->comm.get());
  }
}

Trainer::~Trainer() = default;

TrainOutcome Trainer::Run(bool resume) {
  try {
    return impl_->Run(resume);
  } catch (...) {
    RethrowForRank(impl_->comm.get());
  }
}

uint64_t Trainer::ParameterDigest() const { return impl_->Digest(); }

int Trainer::rank() const { return impl_->rank; }
int Trainer::world_size() const { return impl_->world; }

void Trainer::set_update_callback(std::function<void(int64_t)> cb) {
  impl_->update_callback = std::move(cb);
}

}  // namespace vsl::agents
