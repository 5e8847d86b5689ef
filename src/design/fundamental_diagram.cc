#include "src/design/fundamental_diagram.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "src/model/flux.h"
#include "src/util/input_error.h"

namespace vsl::design {
namespace {

[[noreturn]] void Fail(const std::string& msg) { throw InputError(msg); }

void CheckSamples(const std::vector<double>& density, const std::vector<double>& y, const char* fit,
                  const char* yname) {
  if (density.size() != y.size()) {
    std::ostringstream os;
    os << fit << ": " << density.size() << " density samples but " << y.size() << " " << yname
       << " samples";
    Fail(os.str());
  }
  if (density.size() < 2) {
    std::ostringstream os;
    os << fit << ": need at least 2 samples, got " << density.size();
    Fail(os.str());
  }
  for (std::size_t i = 0; i < density.size(); ++i) {
    if (!std::isfinite(density[i]) || density[i] < 0.0 || !std::isfinite(y[i])) {
      std::ostringstream os;
      os << fit << ": invalid sample " << i << " (density = " << density[i] << ", " << yname
         << " = " << y[i] << "); densities must be finite and >= 0";
      Fail(os.str());
    }
  }
}

}  // namespace

void GreenshieldsFd::Validate(const std::string& prefix) const {
  if (!(std::isfinite(gamma_mps) && gamma_mps > 0.0))
    FailOption(prefix, "gamma_mps", gamma_mps, "finite and > 0");
  if (!(std::isfinite(rho_max_veh_per_m) && rho_max_veh_per_m > 0.0))
    FailOption(prefix, "rho_max_veh_per_m", rho_max_veh_per_m, "finite and > 0");
}

double GreenshieldsFd::Speed(double rho) const {
  return model::Speed(gamma_mps, rho_max_veh_per_m, rho);
}
double GreenshieldsFd::Flux(double rho) const {
  return model::Flux(gamma_mps, rho_max_veh_per_m, rho);
}
double GreenshieldsFd::Density(double v) const {
  return model::DensityFromSpeed(gamma_mps, rho_max_veh_per_m, v);
}
void GreenshieldsFd::DensityFromSpeed(const double* v, std::size_t n, double* rho) const {
  for (std::size_t i = 0; i < n; ++i) rho[i] = Density(v[i]);
}
std::vector<double> GreenshieldsFd::DensityFromSpeed(const std::vector<double>& v) const {
  std::vector<double> rho(v.size());
  DensityFromSpeed(v.data(), v.size(), rho.data());
  return rho;
}

namespace {

// The fitted FD and the RMS residual of the fitted quantity (speed or flow) over the samples.
FdFit MakeFit(double gamma, double rho_max, const std::vector<double>& density,
              const std::vector<double>& observed, double (GreenshieldsFd::*model)(double) const) {
  FdFit fit;
  fit.fd.gamma_mps = gamma;
  fit.fd.rho_max_veh_per_m = rho_max;
  fit.samples = density.size();
  double ss = 0.0;
  for (std::size_t i = 0; i < density.size(); ++i) {
    const double r = observed[i] - (fit.fd.*model)(density[i]);
    ss += r * r;
  }
  fit.rmse = std::sqrt(ss / static_cast<double>(density.size()));
  return fit;
}

}  // namespace

FdFit FitGreenshieldsFromSpeed(const std::vector<double>& density,
                               const std::vector<double>& speed) {
  const char* kFit = "fd calibration (density, speed)";
  CheckSamples(density, speed, kFit, "speed");
  const std::size_t n = density.size();
  // Ordinary least squares v = a + b rho (eq. E:velocity is linear in rho), on centred
  // data for conditioning.
  double mr = 0.0, mv = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    mr += density[i];
    mv += speed[i];
  }
  mr /= n;
  mv /= n;
  double srr = 0.0, srv = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    srr += (density[i] - mr) * (density[i] - mr);
    srv += (density[i] - mr) * (speed[i] - mv);
  }
  if (!(srr > 1e-12 * std::max(1.0, mr * mr) * n)) {
    Fail(std::string(kFit) + ": all densities are (nearly) equal; the slope is undefined");
  }
  const double b = srv / srr;
  const double a = mv - b * mr;
  if (!(a > 0.0) || !(b < 0.0)) {
    std::ostringstream os;
    os << kFit << ": fit v = " << a << " + " << b
       << " rho is not a Greenshields FD (needs intercept > 0 and slope < 0)";
    Fail(os.str());
  }
  return MakeFit(a, -a / b, density, speed, &GreenshieldsFd::Speed);
}

FdFit FitGreenshieldsFromFlow(const std::vector<double>& density, const std::vector<double>& flow) {
  const char* kFit = "fd calibration (density, flow)";
  CheckSamples(density, flow, kFit, "flow");
  const std::size_t n = density.size();
  // Least squares q = c1 rho + c2 rho^2 (eq. E:flux, no intercept): 2x2 normal equations
  // [S2 S3; S3 S4] [c1; c2] = [Sq1; Sq2] with Sk = sum rho^k, Sqk = sum q rho^k. Densities
  // are scaled by their maximum to keep the system well conditioned.
  double scale = 0.0;
  for (double r : density) scale = std::max(scale, r);
  if (!(scale > 0.0)) Fail(std::string(kFit) + ": all densities are zero");
  double s2 = 0.0, s3 = 0.0, s4 = 0.0, q1 = 0.0, q2 = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = density[i] / scale;
    s2 += r * r;
    s3 += r * r * r;
    s4 += r * r * r * r;
    q1 += flow[i] * r;
    q2 += flow[i] * r * r;
  }
  const double det = s2 * s4 - s3 * s3;
  // det = 0 iff all nonzero scaled densities are equal (Cauchy-Schwarz).
  if (!(det > 1e-12 * s2 * s4)) {
    Fail(std::string(kFit) +
         ": need samples at two or more distinct positive densities (singular fit)");
  }
  const double c1 = (q1 * s4 - q2 * s3) / det / scale;
  const double c2 = (s2 * q2 - s3 * q1) / det / (scale * scale);
  if (!(c1 > 0.0) || !(c2 < 0.0)) {
    std::ostringstream os;
    os << kFit << ": fit q = " << c1 << " rho + " << c2
       << " rho^2 is not a Greenshields FD (needs c1 > 0 and c2 < 0)";
    Fail(os.str());
  }
  return MakeFit(c1, -c1 / c2, density, flow, &GreenshieldsFd::Flux);
}

}  // namespace vsl::design
