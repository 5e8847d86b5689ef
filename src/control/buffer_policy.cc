#include "src/control/buffer_policy.h"

#include <algorithm>
#include <cmath>

#include "src/control/control_options.h"
#include "src/util/input_error.h"

namespace vsl::control {

// BufferPolicy::row_width (buffer_policy.h, free of the estimator) counts the zone inputs.
static_assert(kZoneInputs == 2, "row_width's zone inputs are zone_estimate.h's kZoneInputs");

namespace {

[[noreturn]] void Mismatch(const std::string& name, const std::string& what) {
  throw InputError(name + ": incompatible policy: " + what);
}

}  // namespace

double RhoBOfAction(double action, std::optional<double> off_above) {
  // Compared in float32, the actions' type (VecEnv, the TorchScript output): a constant or a
  // policy output of exactly rho_b_max (float 0.3 > double 0.3) still buffers.
  return off_above && static_cast<float>(action) > static_cast<float>(*off_above) ? 0.0 : action;
}

void CheckPolicyOutputs(const double* rho_b, std::size_t batch, double lo, double hi,
                        const std::string& name) {
  const double tol = 1e-6 * std::max(1.0, std::abs(hi));
  for (std::size_t i = 0; i < batch; ++i) {
    if (!std::isfinite(rho_b[i]))
      throw InputError(name + ": policy output " + FormatValue(rho_b[i]) + " (row " +
                       std::to_string(i) + ") is not finite");
    if (rho_b[i] < lo - tol || rho_b[i] > hi + tol)
      throw InputError(name + ": policy output " + FormatValue(rho_b[i]) + " (row " +
                       std::to_string(i) + ") is outside [rho_b_min, rho_b_max] = [" +
                       FormatValue(lo) + ", " + FormatValue(hi) + "]");
  }
}

void CheckPolicyCompatible(const BufferPolicy& policy, const ControlOptions& opts,
                           const std::string& name) {
  const std::vector<double>& off = policy.obs_positions_m();
  if (off.empty()) Mismatch(name, "obs_positions_m is empty");
  const double len = opts.length_m();
  for (std::size_t i = 0; i < off.size(); ++i) {
    if (!std::isfinite(off[i]))
      Mismatch(name, "obs_positions_m[" + std::to_string(i) + "] is not finite");
    if (std::abs(off[i]) > len)
      Mismatch(name, "obs_positions_m[" + std::to_string(i) + "] = " + FormatValue(off[i]) +
                         " m lies farther from any bottleneck than the corridor is long "
                         "(planner.end_m - planner.start_m = " +
                         FormatValue(len) + " m)");
    if (i > 0 && !(off[i] > off[i - 1]))
      Mismatch(name, "obs_positions_m must be strictly increasing, got [" + std::to_string(i - 1) +
                         "] = " + FormatValue(off[i - 1]) + " and [" + std::to_string(i) +
                         "] = " + FormatValue(off[i]));
  }
  if (policy.observes_density() && !opts.density_channel)
    Mismatch(name,
             "the policy observes the density channel (obs_density): set "
             "planner.density_channel = true (and pings with gap_m)");
  if (policy.observes_zone() && !opts.zone_inputs.enabled)
    Mismatch(name,
             "the policy observes the zone inputs (obs_zone): set planner.zone_inputs = true "
             "and its [zone_inputs] (the bottleneck zone's calibrated law)");
  const double lo = policy.rho_b_min(), hi = policy.rho_b_max();
  const bool constant_off = lo == 0.0 && hi == 0.0;  // constant:off
  if (!constant_off && !(std::isfinite(lo) && std::isfinite(hi) && lo > 0.0 && lo <= hi))
    Mismatch(name,
             "need 0 < rho_b_min <= rho_b_max, got " + FormatValue(lo) + ", " + FormatValue(hi));
  const std::optional<double> off_above = policy.rho_b_off_above();
  if (off_above && !(std::isfinite(*off_above) && *off_above >= lo && *off_above < hi))
    Mismatch(name, "need rho_b_min <= rho_b_off_above < rho_b_max, got " + FormatValue(*off_above) +
                       " with [" + FormatValue(lo) + ", " + FormatValue(hi) + "]");
}

ConstantPolicy::ConstantPolicy(double rho_b, std::vector<double> obs_positions_m)
    : rho_b_(rho_b), obs_(std::move(obs_positions_m)) {}

void ConstantPolicy::Query(const float*, std::size_t batch, double* rho_b) {
  std::fill(rho_b, rho_b + batch, rho_b_);
}

std::string ConstantPolicy::Describe() const {
  return rho_b_ == 0.0 ? std::string("constant off (no buffer)")
                       : "constant rho_b " + FormatValue(rho_b_);
}

ScaledPolicy::ScaledPolicy(std::shared_ptr<BufferPolicy> inner, double scale)
    : inner_(std::move(inner)), scale_(scale) {
  if (!inner_) throw std::logic_error("ScaledPolicy: no policy");
  if (!(std::isfinite(scale_) && scale_ > 0.0))
    throw InputError("policy.lane_scale must be finite and > 0, got " + FormatValue(scale_));
}

std::optional<double> ScaledPolicy::rho_b_off_above() const {
  const std::optional<double> off = inner_->rho_b_off_above();
  if (!off) return std::nullopt;
  return *off / scale_;
}

void ScaledPolicy::Query(const float* obs, std::size_t batch, double* rho_b) {
  inner_->Query(obs, batch, rho_b);
  for (std::size_t i = 0; i < batch; ++i) rho_b[i] /= scale_;
}

std::string ScaledPolicy::Describe() const {
  return inner_->Describe() + ", rho_b / " + FormatValue(scale_);
}

}  // namespace vsl::control
