// The AV pass's fast path (step_kernels.inc, MovingBottlenecksKernel): AVs whose flux
// constraint is provably inactive are settled in the gather, without the reconstruction.
// Inline with the default target, so that every instruction-set path inlines the same
// operations (step_kernels.cc).
#ifndef VSL_SRC_MODEL_AV_FAST_PATH_H_
#define VSL_SRC_MODEL_AV_FAST_PATH_H_

#include <algorithm>

namespace vsl::model {

// A sufficient condition for ConstraintActive (moving_bottleneck.h) to be false, in
// floating point, for an alpha-law AV (root = sqrt(1 - alpha)) with maximal speed v in a
// cell of speed limit gamma between neighbour densities rho_l and rho_r: v >= gamma, or
// both neighbours at or above the shock's upper state rho_hat = rho_max (gamma - v) (1 +
// root) / (2 gamma) (flux.h, RhoHat) with a relative margin. Why that suffices: the
// classical Riemann solution sampled at V lies between rho_l and rho_r (a shock takes one
// of them, a rarefaction the values between), and g(r) = f(r) - V r exceeds F_alpha only
// on (rho_chk, rho_hat). g is concave and falls through F_alpha at rho_hat with slope
// -(gamma - V) root, so at r >= rho_hat (1 + delta) it lies at least
// delta rho_hat (gamma - V) root = delta rho_max (gamma - V)^2 root (1 + root) / (2 gamma)
// below F_alpha. The rounding of g(r) and F_alpha is at most about 6 ulps of
// gamma rho_max; with delta = 1e-6, root >= 0.1 and gamma - V >= 1e-3 gamma the margin is
// over 40 times that, so the computed comparison is false too, and the AV's numbers are
// the full pass's (tests/model/step_kernels_test.cc, SettledAvsGiveTheFullPassNumbers).
// Multiplications only: the bound is compared as
// 2 gamma min(rho_l, rho_r) >= rho_max (gamma - V) (1 + root) (1 + delta), whose own
// rounding (a few ulps) is far inside delta.
inline bool ProvablyInactive(double gamma, double rho_max, double v, double root, double rho_l,
                             double rho_r) {
  if (!(v < gamma)) return true;  // ConstraintActive's (s.v < s.gamma) is false
  constexpr double kDelta = 1e-6, kMinRoot = 0.1, kMinGap = 1e-3;
  const double gap = gamma - v;
  if (!(root >= kMinRoot) || !(gap >= kMinGap * gamma)) return false;
  return 2.0 * gamma * std::min(rho_l, rho_r) >= rho_max * gap * (1.0 + root) * (1.0 + kDelta);
}

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_AV_FAST_PATH_H_
