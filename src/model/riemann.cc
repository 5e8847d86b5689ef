// Exact Riemann solutions; see riemann.h for the references (paper Definition
// "Riemann Solution", Temple 1982 minimum-jump rule, Lebacque 1996 demand/supply).
#include "src/model/riemann.h"

#include <algorithm>
#include <cmath>

#include "src/model/flux.h"

namespace vsl::model {
namespace {

// Roots of f(gamma, r) = q: r = rho_max / 2 (1 -+ sqrt(1 - q / capacity)).
double FreeRoot(double gamma, double rho_max, double q) {
  const double s = std::sqrt(std::max(0.0, 1.0 - q / Capacity(gamma, rho_max)));
  return 0.5 * rho_max * (1.0 - s);
}
double CongestedRoot(double gamma, double rho_max, double q) {
  const double s = std::sqrt(std::max(0.0, 1.0 - q / Capacity(gamma, rho_max)));
  return 0.5 * rho_max * (1.0 + s);
}

}  // namespace

RiemannSolution SolveRiemann(double rho_l, double rho_r, double gamma_l, double gamma_r,
                             double rho_max) {
  RiemannSolution s;
  s.rho_l = rho_l;
  s.rho_r = rho_r;
  s.gamma_l = gamma_l;
  s.gamma_r = gamma_r;
  s.rho_max = rho_max;
  const double dl = Demand(gamma_l, rho_max, rho_l);
  const double sr = Supply(gamma_r, rho_max, rho_r);
  s.flux = std::min(dl, sr);
  const double rc = CriticalDensity(rho_max);
  // Left trace: rho_L itself when it is free and fully served; otherwise the congested
  // state carrying q, reached by a wave of non-positive speed.
  if (rho_l <= rc && s.flux >= dl) {
    s.rho_minus = rho_l;
  } else {
    s.rho_minus = CongestedRoot(gamma_l, rho_max, s.flux);
  }
  // Right trace: rho_R itself when it is congested and its supply is used; otherwise the
  // free state carrying q, left behind by a wave of non-negative speed.
  if (rho_r >= rc && s.flux >= sr) {
    s.rho_plus = rho_r;
  } else {
    s.rho_plus = FreeRoot(gamma_r, rho_max, s.flux);
  }
  return s;
}

double RiemannSolution::Sample(double xi) const {
  if (xi < 0.0) return SampleClassicalRiemann(gamma_l, rho_max, rho_l, rho_minus, xi);
  return SampleClassicalRiemann(gamma_r, rho_max, rho_plus, rho_r, xi);
}

ConstrainedRiemannSolution SolveConstrainedRiemann(double rho_l, double rho_r, double gamma_l,
                                                   double gamma_r, double rho_max, double v,
                                                   double alpha) {
  ConstrainedRiemannSolution c;
  c.v = v;
  c.rho_hat = RhoHat(gamma_r, rho_max, alpha, v);
  c.rho_chk = RhoCheck(gamma_r, rho_max, alpha, v);
  const RiemannSolution classical = SolveRiemann(rho_l, rho_r, gamma_l, gamma_r, rho_max);
  const double r = classical.Sample(v);
  const double fr = Flux(gamma_r, rho_max, r);
  const double f_alpha = ConstraintFlux(gamma_r, rho_max, alpha, v);
  c.left = classical;
  c.right = classical;
  if (fr > f_alpha + v * r) {
    c.case_id = 1;
    c.av_speed = v;
    c.left = SolveRiemann(rho_l, c.rho_hat, gamma_l, gamma_r, rho_max);
    c.right = SolveRiemann(c.rho_chk, rho_r, gamma_r, gamma_r, rho_max);
  } else if (fr >= v * r) {
    c.case_id = 2;
    c.av_speed = v;
  } else {
    c.case_id = 3;
    c.av_speed = Speed(gamma_r, rho_max, rho_r);
  }
  return c;
}

double ConstrainedRiemannSolution::Sample(double xi) const {
  if (case_id != 1) return left.Sample(xi);
  return xi < v ? left.Sample(xi) : right.Sample(xi);
}

}  // namespace vsl::model
