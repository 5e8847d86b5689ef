// The buffer-density policy of the runtime planner (paper, "Buffer Design": the RL policy
// selects rho_b from the TSE; DESIGN.md section 7 fixes the TorchScript file contract).
//
// BufferPolicy is the interface the planner uses (tests and benchmarks may implement it
// without LibTorch); TorchPolicy loads an exported TorchScript archive. This header stays
// free of LibTorch: the module lives behind a pointer to an opaque implementation.
//
// Contract checks of TorchPolicy::Load (each failure is a vsl::InputError naming the file
// and the mismatch; an incompatible policy is never reinterpreted):
//   - the archive loads (torch::jit::load) and has a forward method;
//   - format_version is an int equal to kPolicyFormatVersion;
//   - obs_positions_m is a 1-D tensor with >= 1 entries, all finite, strictly increasing
//     (offsets from the standing bottleneck, negative = upstream);
//   - rho_b_min, rho_b_max are finite floats with 0 < rho_b_min <= rho_b_max;
//   - config, created_by are strings (kept for the report);
//   - probe: forward(obs[3, obs_dim]) with uniform speeds 0, 10 and 30 m/s at every
//     observation point must succeed (obs_dim = number of obs_positions_m: a network
//     built for another obs_dim fails here, "obs dim mismatch") and return a [3, 1] tensor
//     of finite values within [rho_b_min, rho_b_max] (tolerance 1e-6 relative).
// Corridor compatibility (CheckPolicyCompatible, done by SpeedPlanner): every offset must
// satisfy |offset| <= end_m - start_m, so that x_bn + offset can lie in the corridor for a
// bottleneck inside it. The smoothed profile is continuous, so any offset is resolvable;
// points that fall outside the corridor for a particular x_bn take the constant
// extrapolation of the profile (its value at the corridor edge) and are counted in the
// plan's report (LanePlan::obs_outside_corridor).
#ifndef VSL_SRC_PLANNER_POLICY_H_
#define VSL_SRC_PLANNER_POLICY_H_

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace vsl::planner {

struct PlannerOptions;

inline constexpr int kPolicyFormatVersion = 1;

class BufferPolicy {
 public:
  virtual ~BufferPolicy() = default;
  // Offsets (m) from the standing bottleneck where the observation samples the smoothed
  // speed, in the order the network expects them.
  virtual const std::vector<double>& obs_positions_m() const = 0;
  virtual double rho_b_min() const = 0;
  virtual double rho_b_max() const = 0;
  // obs: batch rows of obs_positions_m().size() speeds (m/s), row-major. Writes batch
  // rho_b values (veh/m). Implementations throw vsl::InputError when an output is not
  // finite or outside [rho_b_min, rho_b_max].
  virtual void Query(const float* obs, std::size_t batch, double* rho_b) = 0;
  // A short description for logs ("policy.pt (format 1, 12 obs, created_by ...)").
  virtual std::string Describe() const = 0;
};

// Throws vsl::InputError naming the offending offset when the policy's observation points
// cannot be used on this corridor (see header comment).
void CheckPolicyCompatible(const BufferPolicy& policy, const PlannerOptions& opts,
                           const std::string& name);

// Checks one batch of outputs against the policy bounds (shared by every implementation).
void CheckPolicyOutputs(const double* rho_b, std::size_t batch, double lo, double hi,
                        const std::string& name);

class TorchPolicy : public BufferPolicy {
 public:
  // Loads and checks the archive (see header comment). vsl::InputError on any mismatch.
  static std::unique_ptr<TorchPolicy> Load(const std::string& path);
  ~TorchPolicy() override;
  // LibTorch intra-op threads (process-wide, at::set_num_threads). The policy is a small
  // network queried once per update: one thread gives the lowest, steadiest latency.
  static void SetThreads(int threads);

  const std::vector<double>& obs_positions_m() const override { return obs_positions_m_; }
  double rho_b_min() const override { return rho_b_min_; }
  double rho_b_max() const override { return rho_b_max_; }
  void Query(const float* obs, std::size_t batch, double* rho_b) override;
  std::string Describe() const override;

  int format_version() const { return format_version_; }
  const std::string& config() const { return config_; }
  const std::string& created_by() const { return created_by_; }
  const std::string& path() const { return path_; }
  std::size_t queries() const { return queries_; }

 private:
  struct Impl;
  TorchPolicy();
  std::unique_ptr<Impl> impl_;
  std::string path_;
  int format_version_ = 0;
  std::vector<double> obs_positions_m_;
  double rho_b_min_ = 0.0, rho_b_max_ = 0.0;
  std::string config_, created_by_;
  std::size_t queries_ = 0;
};

// A small TorchScript policy that honours the file contract, for benchmarks and smoke
// tests when no trained policy is at hand: rho_b = clamp(a + b * mean(obs), lo, hi)
// with a = hi, b = (lo - hi) / 30 (slower traffic -> lower buffer density). Saved to path.
void WriteSyntheticPolicy(const std::string& path, const std::vector<double>& obs_positions_m,
                          double rho_b_min, double rho_b_max);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_POLICY_H_
