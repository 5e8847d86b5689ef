// Exact Riemann solutions of the PDE-ODE model with Greenshields flux (paper eq. E:main,
// E:flux, E:velocity; F_alpha), used as references in tests and for the constraint check
// of the moving-bottleneck scheme (moving_bottleneck.h).
//
// 1. Classical LWR Riemann problem with a jump of gamma at x = 0 (paper eq.
//    E:Riemann_condition), solved by the minimum-jump / Godunov-consistent rule
//    (Temple 1982; the demand-supply form of Lebacque 1996): the interface flux is
//    q = min(D(gamma_L, rho_L), S(gamma_R, rho_R)); a stationary jump at x = 0 connects
//    rho_- (left trace, f(gamma_L, rho_-) = q) and rho_+ (right trace,
//    f(gamma_R, rho_+) = q), and classical waves of negative (positive) speed join rho_L
//    to rho_- (rho_+ to rho_R).
// 2. The constrained Riemann solver of the paper, Definition "Riemann Solution" (after
//    Delle Monache & Goatin 2014), for one AV starting at x = 0 in the right region with
//    maximal speed V and capacity reduction alpha: the three cases (non-classical shock;
//    classical with the AV at V; AV slowed down by traffic).
#ifndef VSL_SRC_MODEL_RIEMANN_H_
#define VSL_SRC_MODEL_RIEMANN_H_

#include "src/model/flux.h"

namespace vsl::model {

// Classical Riemann problem of rho_t + f(gamma, rho)_x = 0 with constant gamma, sampled at
// xi = x / t: a shock (rho_l < rho_r) at the Rankine-Hugoniot speed
// gamma (1 - (rho_l + rho_r) / rho_max), or a rarefaction (rho_l > rho_r) with
// rho(xi) = rho_max / 2 (1 - xi / gamma) between f'(rho_l) and f'(rho_r).
// Inline and branch-free: the moving-bottleneck pass samples it for every AV in every step
// (moving_bottleneck.h, ReconstructAvCell). Both wave patterns are evaluated and the one
// that applies is selected, so the value is the same as with branches.
inline double SampleClassicalRiemann(double gamma, double rho_max, double rho_l, double rho_r,
                                     double xi) {
  const double s = gamma * (1.0 - (rho_l + rho_r) / rho_max);  // Rankine-Hugoniot speed
  const double shock = xi < s ? rho_l : rho_r;                 // shock (or constant state)
  const double a = CharSpeed(gamma, rho_max, rho_l);
  const double b = CharSpeed(gamma, rho_max, rho_r);
  const double fan = 0.5 * rho_max * (1.0 - xi / gamma);  // inverse of f'(rho) = xi
  const bool before_fan = xi <= a;  // comparisons first: none is evaluated conditionally
  const bool after_fan = xi >= b;
  const double rarefaction = before_fan ? rho_l : (after_fan ? rho_r : fan);
  return rho_l <= rho_r ? shock : rarefaction;
}

// Solution of the Riemann problem with a gamma jump at x = 0 (see 1. above).
struct RiemannSolution {
  double rho_l = 0.0, rho_r = 0.0;
  double gamma_l = 1.0, gamma_r = 1.0;
  double rho_max = 1.0;
  double flux = 0.0;       // q through x = 0
  double rho_minus = 0.0;  // trace at x = 0-
  double rho_plus = 0.0;   // trace at x = 0+
  // rho(x / t); xi < 0 samples the left part, xi >= 0 the right one.
  double Sample(double xi) const;
};
RiemannSolution SolveRiemann(double rho_l, double rho_r, double gamma_l, double gamma_r,
                             double rho_max);

// The paper's constrained Riemann solver (Definition "Riemann Solution").
struct ConstrainedRiemannSolution {
  int case_id = 2;        // 1: non-classical shock at x = V t; 2: classical, AV at V;
                          // 3: classical, AV at v(gamma_R, rho_R)
  double av_speed = 0.0;  // dy/dt of the AV
  double rho_hat = 0.0;   // non-classical states (paper: hat rho_R, check rho_R)
  double rho_chk = 0.0;
  double v = 0.0;         // the AV's maximal speed V (paper: V^(R))
  RiemannSolution left;   // case 1: R(rho_L, rho_hat; gamma_L, gamma_R), else the classical one
  RiemannSolution right;  // case 1: R(rho_chk, rho_R; gamma_R, gamma_R)
  double Sample(double xi) const;
};
// The AV starts at x = 0 in the right region (gamma_R); v > 0 and alpha in (0, 1).
// Case 3 assumes, as the paper, that the classical solution is rho_R at the AV.
ConstrainedRiemannSolution SolveConstrainedRiemann(double rho_l, double rho_r, double gamma_l,
                                                   double gamma_r, double rho_max, double v,
                                                   double alpha);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_RIEMANN_H_
