// The buffer-density policy interface of the control layer (paper, "Buffer Design": the RL
// policy selects rho_b from the TSE), free of LibTorch like tse::SpeedPredictor:
// src/planner/policy.h's TorchPolicy implements it for an exported TorchScript archive
// (DESIGN.md section 7), the registry (controller.h) for constants, tests without LibTorch.
//
// Corridor compatibility (CheckPolicyCompatible, done by ControlPipeline): every offset
// must satisfy |offset| <= end_m - start_m, so that x_bn + offset can lie in the corridor
// for a bottleneck inside it. The smoothed profile is continuous, so any offset is
// resolvable; points that fall outside the corridor for a particular x_bn take the
// constant extrapolation of the profile (its value at the corridor edge) and are counted
// in the plan's report (LanePlan::obs_outside_corridor).
//
// "No buffer" as an action (issue 26, opt-in): a policy whose action range includes "off"
// has rho_b_off_above() = the top of the buffers, rho_b_max() = the top of the range; an
// action a in (rho_b_off_above, rho_b_max] means no buffer, which the design takes as
// rho_b = 0 (src/design/buffer_design.h, kOff: target = the smoothed TSE exactly). The env
// ([action] off_band_veh_per_m: rho_b_off_above = rho_b_max_veh_per_m, the range's top
// rho_b_max_veh_per_m + off_band_veh_per_m) and every BufferPolicy map an action with the
// one RhoBOfAction, so that the planner reads an action as the env did. Query() returns the
// mapped rho_b (0 for "off"). Without "off" the map is the identity, bit for bit.
#ifndef VSL_SRC_CONTROL_BUFFER_POLICY_H_
#define VSL_SRC_CONTROL_BUFFER_POLICY_H_

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace vsl::control {

struct ControlOptions;

// The rho_b an action designs with: 0 ("off") when off_above is set and action > *off_above
// in float32 (the actions' type: float(rho_b_max) itself still buffers), the action itself
// otherwise (header comment).
double RhoBOfAction(double action, std::optional<double> off_above);

class BufferPolicy {
 public:
  virtual ~BufferPolicy() = default;
  // Offsets (m) from the bottleneck head x_bn where the observation samples the smoothed
  // speed, in the order the network expects them.
  virtual const std::vector<double>& obs_positions_m() const = 0;
  virtual double rho_b_min() const = 0;
  virtual double rho_b_max() const = 0;
  // Set when the action range includes "off": outputs above it mean no buffer (header).
  virtual std::optional<double> rho_b_off_above() const { return std::nullopt; }
  // obs: batch rows of obs_positions_m().size() speeds (m/s), row-major. Writes batch
  // rho_b values (veh/m; 0: "off", RhoBOfAction). Implementations throw vsl::InputError when an
  // output is not finite or outside [rho_b_min, rho_b_max] (CheckPolicyOutputs).
  virtual void Query(const float* obs, std::size_t batch, double* rho_b) = 0;
  // A short description for logs ("policy.pt (format 1, 12 obs, created_by ...)").
  virtual std::string Describe() const = 0;
};

// Throws vsl::InputError naming the offending offset when the policy's observation points
// cannot be used on this corridor, or its bounds are not 0 < rho_b_min <= rho_b_max (the
// constant "off" has rho_b_min = rho_b_max = 0) with rho_b_off_above in [rho_b_min,
// rho_b_max).
void CheckPolicyCompatible(const BufferPolicy& policy, const ControlOptions& opts,
                           const std::string& name);

// Checks one batch of outputs against the policy bounds (shared by every implementation).
void CheckPolicyOutputs(const double* rho_b, std::size_t batch, double lo, double hi,
                        const std::string& name);

// rho_b = a constant, whatever the observation (the registry's constant:<rho_b>; rho_b = 0
// is constant:off, no buffer anywhere: the target is the smoothed TSE). Its
// observation points are the ones given (the env's or the planner's offsets), so that a
// constant's plan reports the same observation a policy would get.
class ConstantPolicy : public BufferPolicy {
 public:
  explicit ConstantPolicy(double rho_b, std::vector<double> obs_positions_m = {0.0});
  const std::vector<double>& obs_positions_m() const override { return obs_; }
  double rho_b_min() const override { return rho_b_; }
  double rho_b_max() const override { return rho_b_; }
  void Query(const float* obs, std::size_t batch, double* rho_b) override;
  std::string Describe() const override;

 private:
  double rho_b_;
  std::vector<double> obs_;
};

// A policy trained in other density units: rho_b / scale. A policy trained on a corridor
// whose densities cover `scale` lanes (configs/default.toml: 4) applied to one lane
// (the one-lane microsimulation) asks for rho_b / scale veh/m of that lane.
class ScaledPolicy : public BufferPolicy {
 public:
  ScaledPolicy(std::shared_ptr<BufferPolicy> inner, double scale);
  const std::vector<double>& obs_positions_m() const override { return inner_->obs_positions_m(); }
  double rho_b_min() const override { return inner_->rho_b_min() / scale_; }
  double rho_b_max() const override { return inner_->rho_b_max() / scale_; }
  std::optional<double> rho_b_off_above() const override;
  void Query(const float* obs, std::size_t batch, double* rho_b) override;
  std::string Describe() const override;

 private:
  std::shared_ptr<BufferPolicy> inner_;
  double scale_;
};

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_BUFFER_POLICY_H_
