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

// The layout of the rows a policy with observation memory takes (issue 27;
// observation_memory.h has the row layout and the ring).
struct MemoryLayout {
  int snapshots = 1;  // K >= 1 (observation.memory_snapshots)
  int actions = 0;    // A >= 0 (observation.memory_actions)
  bool on() const { return snapshots > 1 || actions > 0; }
  std::size_t Dim(std::size_t n) const {
    return static_cast<std::size_t>(snapshots) * n + static_cast<std::size_t>(actions);
  }
  // vsl::KeyError naming <prefix>.memory_snapshots / memory_actions (1..64, 0..64).
  void Validate(const std::string& prefix) const;
  // "stacked K=3 x 13 obs + 2 actions" (for reports and the archive's obs_layout).
  std::string Describe(std::size_t n) const;
  bool operator==(const MemoryLayout& o) const {
    return snapshots == o.snapshots && actions == o.actions;
  }
  bool operator!=(const MemoryLayout& o) const { return !(*this == o); }
};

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
  // Observation memory (observation_memory.h): the layout of the rows Query takes,
  // input_dim() = memory().Dim(obs_positions_m().size()) values each. Memoryless (the
  // default): the plain observation rows. The pipeline queries with plain rows only, so a
  // policy with memory reaches it wrapped in a MemoryPolicy (control::WithMemory).
  virtual MemoryLayout memory() const { return {}; }
  // The density channel (issue 27): each observation row is the speeds at obs_positions_m,
  // then the densities there (veh/m, pipeline.h ObserveDensityAt); false: speeds only.
  virtual bool observes_density() const { return false; }
  // The zone inputs (issue 27 item 5, zone_estimate.h): each row ends with q_cap_hat (veh/s)
  // and rho_zone (veh/m), kZoneInputs values; false: without them.
  virtual bool observes_zone() const { return false; }
  std::size_t row_width() const {
    return obs_positions_m().size() * (observes_density() ? 2 : 1) + (observes_zone() ? 2 : 0);
  }
  std::size_t input_dim() const { return memory().Dim(row_width()); }
  // Stateful policies (MemoryPolicy): ControlPipeline::Update calls this before its query
  // with the update's time, the planner's staleness and the lane index of each row of the
  // query (a lane's rows run upstream to downstream: its last row is its primary site); a
  // non-empty result is a warning for the log (the memory was reinitialised). ResetMemory
  // forgets all state.
  virtual std::string BeginUpdate(double /*now*/, double /*max_age_s*/,
                                  const std::vector<std::size_t>& /*row_lane*/) {
    return {};
  }
  virtual void ResetMemory() {}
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
  MemoryLayout memory() const override { return inner_->memory(); }
  bool observes_density() const override { return inner_->observes_density(); }
  bool observes_zone() const override { return inner_->observes_zone(); }
  std::string BeginUpdate(double now, double max_age_s,
                          const std::vector<std::size_t>& row_lane) override {
    return inner_->BeginUpdate(now, max_age_s, row_lane);
  }
  void ResetMemory() override { inner_->ResetMemory(); }

 private:
  std::shared_ptr<BufferPolicy> inner_;
  double scale_;
};

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_BUFFER_POLICY_H_
