// Export of a trained policy (DESIGN.md section 7). No LibTorch in this header.
//
// TorchScriptExporter writes one self-contained TorchScript archive (torch::jit::load in
// C++, torch.jit.load in Python):
//   forward(obs: Tensor[B, obs_dim] float32) -> Tensor[B, 1]
//       the deterministic rho_b (veh/m) = squashed Gaussian mean, clamped to
//       [rho_b_min, rho_b_max]; obs in physical units, normalization inside the module:
//       x = clamp((obs - obs_mean) / obs_std, -obs_clip, obs_clip), then the actor MLP.
//   parameters: actor_l<k>_weight / _bias, mean_head_weight / _bias
//   buffers:    obs_mean, obs_std (float32, std = sqrt(var + 1e-8))
//   attributes: format_version (int, kPolicyFormatVersion), obs_positions_m (Tensor, float64,
//       offsets from the standing bottleneck, negative = upstream), rho_b_min, rho_b_max,
//       obs_clip (float), config (str, the training config), created_by (str), and
//       rho_b_off_above (float, only when the action range includes "off", issue 26: the
//       training config's [action] rho_b_max_veh_per_m with off_band_veh_per_m > 0; outputs
//       above it mean no buffer, src/control/buffer_policy.h RhoBOfAction); with
//       observation memory (issue 27, the training config's [observation]
//       memory_snapshots > 1 or memory_actions > 0) also obs_snapshots, obs_actions (int)
//       and obs_layout (str): obs_dim = obs_snapshots * len(obs_positions_m) + obs_actions,
//       the row of src/control/observation_memory.h. Absent: one snapshot, no actions.
//       With the density channel ([observation] density_channel) obs_density (int 1): each
//       row is the speeds, then the densities, at obs_positions_m (twice as wide).
//       With the zone inputs ([planner] zone_inputs) obs_zone (int 1) and obs_layout: each
//       row ends with q_cap_hat and rho_zone (src/control/zone_estimate.h, 2 more values).
// The file is written atomically (temporary + rename).
#ifndef VSL_AGENTS_EXPORT_H_
#define VSL_AGENTS_EXPORT_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace vsl::agents {

class ActorCriticImpl;

constexpr int64_t kPolicyFormatVersion = 1;

struct ExportInput {
  std::shared_ptr<ActorCriticImpl> policy;  // the trained network (weights + normalizer)
  std::vector<double> obs_positions_m;      // size obs_dim
  double rho_b_min = 0.0, rho_b_max = 0.0;  // action bounds, veh/m
  std::optional<double> rho_b_off_above;    // set when the range includes "off"
  int obs_snapshots = 1, obs_actions = 0;   // observation memory (control::MemoryLayout)
  bool obs_density = false;                 // rows hold the densities after the speeds
  bool obs_zone = false;                    // rows end with the zone inputs ([planner] zone_inputs)
  std::string config;                       // training config (TOML)
  std::string created_by;
};

class PolicyExporter {
 public:
  virtual ~PolicyExporter() = default;
  virtual void Export(const ExportInput& input, const std::string& out_path) = 0;
};

class TorchScriptExporter : public PolicyExporter {
 public:
  void Export(const ExportInput& input, const std::string& out_path) override;
};

// A checkpoint file, or a run directory (-> its best.pt, else its newest ckpt_<update>.pt).
// Throws vsl::InputError when nothing is found.
std::string ResolveCheckpointPath(const std::string& checkpoint_or_run_dir);

// Reads a training checkpoint (checkpoint.h) into an ExportInput; rho_b_off_above from the
// training config's [action] (vsl::InputError when it disagrees with the checkpoint's
// action range).
ExportInput LoadExportInput(const std::string& checkpoint_path, const std::string& created_by);

}  // namespace vsl::agents

#endif  // VSL_AGENTS_EXPORT_H_
