// The part of the moving-bottleneck reconstruction (moving_bottleneck.h; Chalons, Delle
// Monache & Goatin 2017) that depends only on the AV's cell speed limit gamma, its
// capacity reduction alpha and its maximal speed V: the constraint flux F_alpha and the
// two states of the non-classical shock (flux.h; paper, definition of F_alpha). The
// one-lane car-following law is the same shock with alpha = alpha_cf(V) (flux.h).
#ifndef VSL_SRC_MODEL_AV_SHOCK_H_
#define VSL_SRC_MODEL_AV_SHOCK_H_

#include <algorithm>
#include <limits>

#include "src/model/flux.h"

namespace vsl::model {

// What depends only on (gamma, rho_max, alpha, V): the constraint flux and the states of
// the non-classical shock with their fluxes. The correction pass keeps one per AV and
// recomputes it only when one of these changes (rarely: a dynamic zone, a new cell's
// target speed), which saves two square roots and six divisions per AV and step; a kept
// value is the same number as a recomputed one, so results do not depend on it.
struct AvShock {
  double gamma = std::numeric_limits<double>::quiet_NaN();  // key (NaN: never equal)
  double rho_max = 0.0, alpha = 0.0, v = 0.0;               // key
  double jam_spacing_m = 0.0, time_headway_s = 0.0;         // key (car-following law)
  bool car_following = false;                               // key
  double f_alpha = 0.0;                 // ConstraintFlux(gamma, rho_max, alpha, v)
  double rho_hat = 0.0, rho_chk = 0.0;  // RhoHat / RhoCheck at max(v, 0)
  double flux_hat = 0.0;                // f(rho_hat)
  double supply_hat = 0.0;              // S(rho_hat)
  double demand_chk = 0.0;              // D(rho_chk)
  bool Matches(double g, double r, double a, double w) const {
    return g == gamma && r == rho_max && a == alpha && w == v && !car_following;
  }
  bool MatchesCarFollowing(double g, double r, double s, double t, double w) const {
    return g == gamma && r == rho_max && s == jam_spacing_m && t == time_headway_s && w == v &&
           car_following;
  }
};
inline AvShock MakeAvShock(double gamma, double rho_max, double alpha, double v) {
  AvShock s;
  s.gamma = gamma;
  s.rho_max = rho_max;
  s.alpha = alpha;
  s.v = v;
  s.f_alpha = ConstraintFlux(gamma, rho_max, alpha, v);
  const double w = std::max(v, 0.0);
  s.rho_hat = RhoHat(gamma, rho_max, alpha, w);
  s.rho_chk = RhoCheck(gamma, rho_max, alpha, w);
  s.flux_hat = Flux(gamma, rho_max, s.rho_hat);
  s.supply_hat = Supply(gamma, rho_max, s.rho_hat);
  s.demand_chk = Demand(gamma, rho_max, s.rho_chk);
  return s;
}
// The one-lane law (flux.h, CarFollowingAlpha): the alpha shock whose downstream state
// carries q_cf(V) = V / (s + V T). Keyed on (gamma, rho_max, s, T, V).
inline AvShock MakeCarFollowingAvShock(double gamma, double rho_max, double jam_spacing_m,
                                       double time_headway_s, double v) {
  AvShock s = MakeAvShock(
      gamma, rho_max,
      CarFollowingAlpha(gamma, rho_max, jam_spacing_m, time_headway_s, std::max(v, 0.0)), v);
  s.car_following = true;
  s.jam_spacing_m = jam_spacing_m;
  s.time_headway_s = time_headway_s;
  return s;
}

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_AV_SHOCK_H_
