// Same-step autoreset bookkeeping (vec_env_base.h).
#include "envs/vec_env_base.h"

#include <algorithm>
#include <cmath>
#include <istream>
#include <ostream>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace vsl::envs {

struct VecEnvBase::Arena {
  explicit Arena(int threads)
      : arena(threads > 0 ? threads : tbb::task_arena::automatic) {}
  tbb::task_arena arena;
};

VecEnvBase::VecEnvBase(EnvSpec spec, int num_envs, int threads)
    : spec_(std::move(spec)), num_envs_(num_envs) {
  if (num_envs < 1) throw std::invalid_argument("VecEnv: num_envs must be >= 1");
  if (threads < 0) throw std::invalid_argument("VecEnv: threads must be >= 0");
  arena_ = std::make_unique<Arena>(threads);
  episode_step_.assign(num_envs, 0);
  episode_return_.assign(num_envs, 0.0);
}

VecEnvBase::~VecEnvBase() = default;

void VecEnvBase::ParallelFor(int n, const std::function<void(int)>& f) {
  arena_->arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, n, 1), [&](const tbb::blocked_range<int>& r) {
      for (int i = r.begin(); i < r.end(); ++i) f(i);
    });
  });
}

void VecEnvBase::Reset(uint64_t seed, std::vector<float>* obs) {
  const int d = spec_.obs_dim;
  obs->assign(static_cast<size_t>(num_envs_) * d, 0.0f);
  ParallelFor(num_envs_, [&](int i) {
    ResetEnv(i, true, seed + static_cast<uint64_t>(i), obs->data() + static_cast<size_t>(i) * d);
    episode_step_[i] = 0;
    episode_return_[i] = 0.0;
  });
  was_reset_ = true;
}

void VecEnvBase::Step(const std::vector<float>& actions, StepResult* out) {
  if (!was_reset_) throw std::logic_error("VecEnv::Step called before Reset");
  if (static_cast<int>(actions.size()) != num_envs_) {
    throw std::invalid_argument("VecEnv::Step: " + std::to_string(actions.size()) +
                                " actions for " + std::to_string(num_envs_) + " envs");
  }
  for (int i = 0; i < num_envs_; ++i) {
    if (!std::isfinite(actions[i]))
      throw std::invalid_argument("VecEnv::Step: action of env " + std::to_string(i) +
                                  " is not finite");
  }
  const int d = spec_.obs_dim;
  const size_t nd = static_cast<size_t>(num_envs_) * d;
  out->obs.resize(nd);
  out->final_obs.assign(nd, 0.0f);
  out->reward.assign(num_envs_, 0.0f);
  out->terminated.assign(num_envs_, 0);
  out->truncated.assign(num_envs_, 0);
  out->info.assign(num_envs_, EnvInfo{});
  ParallelFor(num_envs_, [&](int i) {
    if (!autoreset_ && episode_step_[i] >= spec_.max_episode_steps) {
      throw std::logic_error("VecEnv::Step: env " + std::to_string(i) +
                             " finished its episode (autoreset off): Reset first");
    }
    const double a =
        std::clamp(static_cast<double>(actions[i]), spec_.action_low, spec_.action_high);
    float* obs = out->obs.data() + static_cast<size_t>(i) * d;
    bool terminated = false;
    EnvInfo& info = out->info[i];
    StepEnv(i, a, obs, &out->reward[i], &terminated, &info);
    episode_step_[i] += 1;
    episode_return_[i] += out->reward[i];
    info.episode_step = episode_step_[i];
    info.episode_return = episode_return_[i];
    const bool truncated = !terminated && episode_step_[i] >= spec_.max_episode_steps;
    out->terminated[i] = terminated ? 1 : 0;
    out->truncated[i] = truncated ? 1 : 0;
    if (terminated || truncated) {
      float* fin = out->final_obs.data() + static_cast<size_t>(i) * d;
      std::copy(obs, obs + d, fin);
      if (autoreset_) {
        ResetEnv(i, false, 0, obs);
        episode_step_[i] = 0;
        episode_return_[i] = 0.0;
      } else if (terminated) {
        episode_step_[i] = spec_.max_episode_steps;  // marks the env as finished
      }
    }
  });
}

void VecEnvBase::SaveBase(std::ostream& os) const {
  using namespace state_io;
  Write<int32_t>(os, num_envs_);
  Write<int32_t>(os, spec_.obs_dim);
  Write<uint8_t>(os, was_reset_ ? 1 : 0);
  WriteVec(os, episode_step_);
  WriteVec(os, episode_return_);
}

void VecEnvBase::LoadBase(std::istream& is) {
  using namespace state_io;
  const int32_t n = Read<int32_t>(is);
  const int32_t d = Read<int32_t>(is);
  if (n != num_envs_ || d != spec_.obs_dim) {
    throw std::runtime_error("LoadState: state has " + std::to_string(n) + " envs of obs_dim " +
                             std::to_string(d) + ", this env has " + std::to_string(num_envs_) +
                             " of " + std::to_string(spec_.obs_dim));
  }
  was_reset_ = Read<uint8_t>(is) != 0;
  std::vector<int> steps;
  std::vector<double> returns;
  ReadVec(is, &steps);
  ReadVec(is, &returns);
  if (static_cast<int>(steps.size()) != num_envs_ || static_cast<int>(returns.size()) != num_envs_)
    throw std::runtime_error("LoadState: corrupt episode counters");
  episode_step_ = std::move(steps);
  episode_return_ = std::move(returns);
}

namespace state_io {

void WriteRaw(std::ostream& os, const void* p, size_t n) {
  os.write(static_cast<const char*>(p), static_cast<std::streamsize>(n));
}

void ReadRaw(std::istream& is, void* p, size_t n) {
  is.read(static_cast<char*>(p), static_cast<std::streamsize>(n));
  if (!is) throw std::runtime_error("LoadState: truncated state");
}

void WriteString(std::ostream& os, const std::string& s) {
  Write<uint64_t>(os, s.size());
  WriteRaw(os, s.data(), s.size());
}

std::string ReadString(std::istream& is) {
  const uint64_t n = Read<uint64_t>(is);
  if (n > (uint64_t{1} << 32)) throw std::runtime_error("LoadState: corrupt string size");
  std::string s(n, '\0');
  if (n) ReadRaw(is, s.data(), n);
  return s;
}

}  // namespace state_io

}  // namespace vsl::envs
