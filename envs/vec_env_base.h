// Bookkeeping shared by vectorized environments (vec_env.h contract): per-env episode step
// counts and returns, action clipping, truncation at spec().max_episode_steps, same-step
// autoreset with final_obs, per-env seeds seed + i, and a TBB loop over envs whose result
// does not depend on the thread count (each env is advanced by one task, no shared state).
// A concrete env implements ResetEnv / StepEnv for one env and its own state (de)serialization.
#ifndef VSL_ENVS_VEC_ENV_BASE_H_
#define VSL_ENVS_VEC_ENV_BASE_H_

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "envs/vec_env.h"

namespace vsl::envs {

class VecEnvBase : public VecEnv {
 public:
  // threads: 0 = all cores (TBB default), else an upper bound. Results do not depend on it.
  VecEnvBase(EnvSpec spec, int num_envs, int threads);
  ~VecEnvBase() override;

  const EnvSpec& spec() const override { return spec_; }
  int num_envs() const override { return num_envs_; }
  // Env i is seeded with seed + i and starts a new episode.
  void Reset(uint64_t seed, std::vector<float>* obs) override;
  // Actions are clipped to [spec().action_low, action_high]; a non-finite action throws
  // std::invalid_argument (before any env is stepped). On termination or truncation the
  // env's last observation goes to final_obs and, with autoreset on (the default), obs is
  // the first observation of the env's next episode (drawn from the env's own RNG). The
  // info of that step still describes the finished episode: info.episode_step is its
  // length and info.episode_return its return; the next step reports episode_step = 1.
  void Step(const std::vector<float>& actions, StepResult* out) override;

  // Evaluation only: with autoreset off, a finished env is left as it is (its state at the
  // end of the episode can be read) and must be Reset() before stepping again.
  void SetAutoreset(bool on) { autoreset_ = on; }
  bool autoreset() const { return autoreset_; }
  int episode_step(int i) const { return episode_step_[i]; }

 protected:
  // Starts a new episode of env i into obs (spec().obs_dim floats). reseed: seed the env's
  // RNGs with `seed` first (Reset); otherwise draw from the env's current RNG (autoreset).
  virtual void ResetEnv(int i, bool reseed, uint64_t seed, float* obs) = 0;
  // Advances env i by one step with the clipped action; writes the observation after the
  // step, the reward, whether the MDP terminated, and the info (episode fields are filled
  // in by the base).
  virtual void StepEnv(int i, double action, float* obs, float* reward, bool* terminated,
                       EnvInfo* info) = 0;
  // Runs f(i) for i in [0, n) on the env's arena, one task per index.
  void ParallelFor(int n, const std::function<void(int)>& f);

  // Base bookkeeping for SaveState/LoadState of derived classes.
  void SaveBase(std::ostream& os) const;
  void LoadBase(std::istream& is);

 private:
  EnvSpec spec_;
  int num_envs_;
  struct Arena;  // a tbb::task_arena (kept out of this header)
  std::unique_ptr<Arena> arena_;
  bool autoreset_ = true;
  bool was_reset_ = false;
  std::vector<int> episode_step_;
  std::vector<double> episode_return_;
};

// Little-endian-agnostic raw binary helpers for state strings (same machine round trips).
namespace state_io {
void WriteRaw(std::ostream& os, const void* p, size_t n);
void ReadRaw(std::istream& is, void* p, size_t n);
template <class T>
void Write(std::ostream& os, const T& v) {
  WriteRaw(os, &v, sizeof(T));
}
template <class T>
T Read(std::istream& is) {
  T v;
  ReadRaw(is, &v, sizeof(T));
  return v;
}
template <class T>
void WriteVec(std::ostream& os, const std::vector<T>& v) {
  Write<uint64_t>(os, v.size());
  if (!v.empty()) WriteRaw(os, v.data(), v.size() * sizeof(T));
}
template <class T>
void ReadVec(std::istream& is, std::vector<T>* v) {
  const uint64_t n = Read<uint64_t>(is);
  if (n > (uint64_t{1} << 32)) throw std::runtime_error("LoadState: corrupt vector size");
  v->resize(n);
  if (n) ReadRaw(is, v->data(), n * sizeof(T));
}
void WriteString(std::ostream& os, const std::string& s);
std::string ReadString(std::istream& is);
}  // namespace state_io

}  // namespace vsl::envs

#endif  // VSL_ENVS_VEC_ENV_BASE_H_
