// The buffer-density policy of the runtime planner (paper, "Buffer Design": the RL policy
// selects rho_b from the TSE; DESIGN.md section 7 fixes the TorchScript file contract).
//
// TorchPolicy loads an exported TorchScript archive and implements the control layer's
// torch-free control::BufferPolicy (src/control/buffer_policy.h), which the pipeline
// queries. This header stays free of LibTorch: the module lives behind a pointer to an
// opaque implementation.
//
// Contract checks of TorchPolicy::Load (each failure is a vsl::InputError naming the file
// and the mismatch; an incompatible policy is never reinterpreted):
//   - the archive loads (torch::jit::load) and has a forward method;
//   - format_version is an int equal to kPolicyFormatVersion;
//   - obs_positions_m is a 1-D tensor with >= 1 entries, all finite, strictly increasing
//     (offsets from the standing bottleneck, negative = upstream);
//   - rho_b_min, rho_b_max are finite floats with 0 < rho_b_min <= rho_b_max;
//   - rho_b_off_above (optional, issue 26): a finite float in [rho_b_min, rho_b_max) when
//     the action range includes "off" (outputs above it: no buffer, control::RhoBOfAction);
//     absent in archives made before it, which mean "no off";
//   - obs_snapshots, obs_actions (optional, issue 27): ints, 1..64 and 0..64, the
//     observation memory (src/control/observation_memory.h); Query then takes rows of
//     obs_snapshots * len(obs_positions_m) + obs_actions values, and the pipeline reaches it
//     through control::WithMemory; absent: one snapshot, no actions (every older archive);
//   - obs_density (optional, issue 27): an int, 1 when each row holds the densities after
//     the speeds (the density channel; the planner then needs planner.density_channel);
//   - obs_zone (optional, issue 27 item 5): an int, 1 when each row ends with the zone
//     inputs (q_cap_hat veh/s, rho_zone veh/m; src/control/zone_estimate.h; the planner then
//     needs planner.zone_inputs and its [zone_inputs]); absent: without them (every older archive);
//   - config, created_by are strings (kept for the report);
//   - probe: forward(obs[3, obs_dim]) with uniform speeds 0, 10 and 30 m/s at every
//     observation point must succeed (obs_dim = number of obs_positions_m: a network
//     built for another obs_dim fails here, "obs dim mismatch") and return a [3, 1] tensor
//     of finite values within [rho_b_min, rho_b_max] (tolerance 1e-6 relative).
// Corridor compatibility: control::CheckPolicyCompatible (buffer_policy.h).
#ifndef VSL_SRC_PLANNER_POLICY_H_
#define VSL_SRC_PLANNER_POLICY_H_

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "src/control/buffer_policy.h"

namespace vsl::planner {

inline constexpr int kPolicyFormatVersion = 1;

class TorchPolicy : public control::BufferPolicy {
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
  std::optional<double> rho_b_off_above() const override { return off_above_; }
  // obs_snapshots / obs_actions of the archive (absent: memoryless).
  control::MemoryLayout memory() const override { return memory_; }
  // obs_density of the archive (absent: speeds only).
  bool observes_density() const override { return density_; }
  // obs_zone of the archive (absent: no zone inputs).
  bool observes_zone() const override { return zone_; }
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
  std::optional<double> off_above_;
  control::MemoryLayout memory_;
  bool density_ = false;
  bool zone_ = false;
  std::string config_, created_by_;
  std::size_t queries_ = 0;
};

// A small TorchScript policy that honours the file contract, for benchmarks and smoke
// tests when no trained policy is at hand: rho_b = clamp(a + b * mean(obs), lo, hi)
// with a = hi, b = (lo - hi) / 30 (slower traffic -> lower buffer density). Saved to path.
// off_above set: the archive's rho_b_off_above (its range includes "off"). memory on: the
// archive's obs_snapshots / obs_actions, and the mean runs over the whole stacked row.
void WriteSyntheticPolicy(const std::string& path, const std::vector<double>& obs_positions_m,
                          double rho_b_min, double rho_b_max,
                          std::optional<double> off_above = std::nullopt,
                          control::MemoryLayout memory = {});

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_POLICY_H_
