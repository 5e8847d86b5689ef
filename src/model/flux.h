// Greenshields fundamental diagram with a piecewise-constant maximal speed gamma(x).
// Paper (../shared/paper): eq. E:flux  f(gamma, rho) = gamma rho (1 - rho / rho_max),
//                          eq. E:velocity v(gamma, rho) = gamma (1 - rho / rho_max),
//                          eq. E:reduced_flux and F_alpha (flux constraint at an AV).
// Demand/supply (Lebacque 1996) give the Godunov flux across cells and across a jump of
// gamma: G = min(D(gamma_L, rho_L), S(gamma_R, rho_R)).
#ifndef VSL_SRC_MODEL_FLUX_H_
#define VSL_SRC_MODEL_FLUX_H_

#include <algorithm>
#include <cmath>

namespace vsl::model {

inline double Flux(double gamma, double rho_max, double rho) {
  return gamma * rho * (1.0 - rho / rho_max);
}
inline double Speed(double gamma, double rho_max, double rho) {
  return gamma * (1.0 - rho / rho_max);
}
// Inverse of Speed on [0, rho_max]: the density at which traffic moves at speed v.
inline double DensityFromSpeed(double gamma, double rho_max, double v) {
  const double s = std::clamp(v / gamma, 0.0, 1.0);
  return rho_max * (1.0 - s);
}
// Characteristic speed f'(rho).
inline double CharSpeed(double gamma, double rho_max, double rho) {
  return gamma * (1.0 - 2.0 * rho / rho_max);
}
inline double CriticalDensity(double rho_max) { return 0.5 * rho_max; }
inline double Capacity(double gamma, double rho_max) { return 0.25 * gamma * rho_max; }

// Demand D(rho) = f(min(rho, rho_c)) and supply S(rho) = f(max(rho, rho_c)).
inline double Demand(double gamma, double rho_max, double rho) {
  return Flux(gamma, rho_max, std::min(rho, CriticalDensity(rho_max)));
}
inline double Supply(double gamma, double rho_max, double rho) {
  return Flux(gamma, rho_max, std::max(rho, CriticalDensity(rho_max)));
}
// Godunov flux at an interface, exact across a jump of gamma (min of demand and supply).
inline double GodunovFlux(double gamma_l, double rho_l, double gamma_r, double rho_r,
                          double rho_max) {
  return std::min(Demand(gamma_l, rho_max, rho_l), Supply(gamma_r, rho_max, rho_r));
}

// Flux constraint at an AV moving at speed w (paper, definition of F_alpha):
//   F_alpha = alpha rho_max (gamma - w)^2 / (4 gamma).
inline double ConstraintFlux(double gamma, double rho_max, double alpha, double w) {
  const double d = gamma - w;
  return alpha * rho_max * d * d / (4.0 * gamma);
}
// The two states of the non-classical shock at an AV moving at V (f(rho) - V rho = F_alpha):
//   rho_hat, rho_chk = rho_max (gamma - V) / (2 gamma) (1 +- sqrt(1 - alpha)).
inline double RhoHat(double gamma, double rho_max, double alpha, double v) {
  return rho_max * (gamma - v) / (2.0 * gamma) * (1.0 + std::sqrt(1.0 - alpha));
}
inline double RhoCheck(double gamma, double rho_max, double alpha, double v) {
  return rho_max * (gamma - v) / (2.0 * gamma) * (1.0 - std::sqrt(1.0 - alpha));
}

// One-lane AV law (issue 16; nobody passes an AV in one lane). The platoon behind an AV
// at w is the car-following equilibrium at speed w, spacing s + w T (s = s0 + vehicle
// length, T the time headway; Treiber & Kesting, "Traffic Flow Dynamics" 2013, sec. 4.2):
//   q_cf(w) = w / (s + w T).
inline double CarFollowingFlow(double jam_spacing_m, double time_headway_s, double w) {
  return w / (jam_spacing_m + w * time_headway_s);
}
// The alpha for which the non-classical shock of the paper's constraint (F_alpha above)
// lets through exactly the one-lane flow: f(rho_chk) = q_cf(w). With rho_chk the
// free-branch root of f(rho) = q_cf(w), F_alpha = q_cf - w rho_chk and
//   alpha_cf(w) = 4 gamma (q_cf(w) - w rho_chk) / (rho_max (gamma - w)^2).
// f(rho_chk) grows with alpha up to the tangent state rho_max (gamma - w) / (2 gamma)
// (alpha = 1, which constrains nothing), so when q_cf(w) is at or above the flux there
// the AV is no bottleneck on this FD and the result is 1. alpha_cf(0) = 0: a stopped AV
// blocks the lane. Result in [0, 1]; gamma > 0, rho_max > 0, 0 <= w.
inline double CarFollowingAlpha(double gamma, double rho_max, double jam_spacing_m,
                                double time_headway_s, double w) {
  if (!(w < gamma)) return 1.0;
  const double q = CarFollowingFlow(jam_spacing_m, time_headway_s, w);
  const double rho_t = rho_max * (gamma - w) / (2.0 * gamma);
  if (!(q < Flux(gamma, rho_max, rho_t))) return 1.0;
  // Free root of gamma rho (1 - rho / rho_max) = q, cancellation-free (q < Q_max here).
  const double rho_chk = 2.0 * q / (gamma * (1.0 + std::sqrt(1.0 - q / Capacity(gamma, rho_max))));
  const double d = gamma - w;
  const double a = 4.0 * gamma * (q - w * rho_chk) / (rho_max * d * d);
  return std::clamp(a, 0.0, 1.0);
}

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_FLUX_H_
