// Greenshields fundamental diagram for the Target Design module (paper, section "Buffer
// Design": in the field the TSE gives speeds only, and a calibrated FD maps
// v(t, x) -> rho~(t, x)). The formulas are those of src/model/flux.h (eq. E:flux,
// E:velocity); this file only adds a value type and least-squares calibration.
#ifndef VSL_SRC_DESIGN_FUNDAMENTAL_DIAGRAM_H_
#define VSL_SRC_DESIGN_FUNDAMENTAL_DIAGRAM_H_

#include <cstddef>
#include <string>
#include <vector>

namespace vsl::design {

// v(rho) = gamma (1 - rho / rho_max), f(rho) = rho v(rho).
struct GreenshieldsFd {
  double gamma_mps = 30.0;         // free-flow speed
  double rho_max_veh_per_m = 0.4;  // jam density (all lanes)

  // Throws vsl::InputError naming `prefix`.gamma_mps / `prefix`.rho_max_veh_per_m.
  void Validate(const std::string& prefix = "fd") const;

  double Speed(double rho) const;  // model::Speed (not clamped)
  double Flux(double rho) const;   // model::Flux
  // Inverse of Speed, clamped to [0, rho_max] (model::DensityFromSpeed): speeds above
  // gamma give 0, speeds <= 0 give rho_max.
  double Density(double v) const;
  // rho[i] = Density(v[i]): the planner's speed -> density map. No allocation.
  void DensityFromSpeed(const double* v, std::size_t n, double* rho) const;
  std::vector<double> DensityFromSpeed(const std::vector<double>& v) const;
};

struct FdFit {
  GreenshieldsFd fd;
  double rmse = 0.0;  // root-mean-square residual of the fitted quantity
                      // (veh/s for the flow fit, m/s for the speed fit)
  std::size_t samples = 0;
};

// Least squares on (density, speed) samples: v = a + b rho is linear, so
// gamma = a, rho_max = -a / b (ordinary least squares in v). RMSE in m/s.
// Throws vsl::InputError on degenerate input: sizes differ, fewer than 2 samples,
// non-finite or negative densities, non-finite speeds, all densities equal, or a fit
// that is not a Greenshields FD (a <= 0 or b >= 0).
FdFit FitGreenshieldsFromSpeed(const std::vector<double>& density,
                               const std::vector<double>& speed);

// Least squares on (density, flow) samples: q = c1 rho + c2 rho^2 (no intercept: q(0)=0),
// gamma = c1, rho_max = -c1 / c2. RMSE in veh/s.
// Throws vsl::InputError on degenerate input: sizes differ, fewer than 2 samples with
// rho > 0 at two distinct densities, non-finite/negative values, or c1 <= 0 / c2 >= 0.
FdFit FitGreenshieldsFromFlow(const std::vector<double>& density, const std::vector<double>& flow);

}  // namespace vsl::design

#endif  // VSL_SRC_DESIGN_FUNDAMENTAL_DIAGRAM_H_
