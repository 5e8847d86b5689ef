// Kernel smoothing of the enhanced TSE (paper, section "Kernel Smoothing"):
//
//   eq. desire_kernel:  vbar(x_a) = int_{x_a}^{x_a+w} K(x_a, x) v(x) dx
//                                   / int_{x_a}^{x_a+w} K(x_a, x) dx
//   eq. desire (uniform K = 1): vbar(x_a) = (1/w) int_{x_a}^{x_a+w} v(x) dx
//
// The window is FORWARD (downstream, +x) only: a vehicle at x_a reacts to the traffic
// ahead of it. Kernels are one-sided, written in s = x - x_a in [0, w], largest at s = 0
// (the vehicle's own position) and decaying downstream:
//   kUniform    K(s) = 1                          (the paper's choice; default)
//   kGaussian   K(s) = exp(-s^2 / (2 sigma^2))     (truncated at s = w)
//   kTriangular K(s) = 1 - s / w
//   kQuartic    K(s) = (1 - (s / w)^2)^2           (biweight)
//
// All four are integrated EXACTLY against the piecewise-linear profile: the integral
// over one linear piece a + b s is a M0 + b M1 with the kernel's moments M0, M1 in
// closed form (polynomials for uniform/triangular/quartic, erf/exp for the Gaussian).
// The uniform kernel uses the profile's cached cumulative integral: O(log J) per query
// (amortized O(1) for ascending queries in the array form); the others cost
// O(number of knots inside the window) per query (one erf/exp pair per knot for the
// Gaussian), i.e. ~1 ms for 500 queries with ~80 knots per window: prefer the uniform
// kernel (the paper's choice) in the RL hot loop.
//
// Truncation at the end of the data: the window is cut to [x_a, min(x_a + w, x_last)]
// where x_last = profile.back_x() (we do not invent traffic downstream of the last
// segment), and the denominator is integrated over the same truncated window, so a
// constant profile stays constant. For x_a >= x_last the result is v(x_last).
// Upstream of the first knot the window uses the constant extrapolation v(x_0).
#ifndef VSL_SRC_DESIGN_KERNEL_SMOOTHING_H_
#define VSL_SRC_DESIGN_KERNEL_SMOOTHING_H_

#include <cstddef>
#include <string>
#include <vector>

#include "src/design/profile.h"

namespace vsl::design {

enum class KernelType { kUniform, kGaussian, kTriangular, kQuartic };

// "uniform", "gaussian", "triangular", "quartic" (lower case; config spelling).
const char* KernelName(KernelType k);
// Inverse of KernelName; throws vsl::InputError naming `key` on an unknown name.
KernelType ParseKernel(const std::string& name, const std::string& key = "kernel");

struct KernelOptions {
  KernelType kernel = KernelType::kUniform;
  double window_m = 500.0;  // w > 0, eq. desire_kernel
  double sigma_m = 250.0;   // Gaussian standard deviation (> 0; only used by kGaussian)
  // Throws vsl::InputError naming `prefix`.window_m / `prefix`.sigma_m.
  void Validate(const std::string& prefix = "smoothing") const;
};

// out[i] = vbar(xq[i]) for arbitrary query positions xq (any order). No allocation.
// opts must be valid (not re-checked here, call Validate() once); profile non-empty.
void SmoothSpeed(const KernelOptions& opts, const SpeedProfile& profile, const double* xq,
                 std::size_t nq, double* out);
// Convenience form.
std::vector<double> SmoothSpeed(const KernelOptions& opts, const SpeedProfile& profile,
                                const std::vector<double>& xq);
// Single query.
double SmoothSpeedAt(const KernelOptions& opts, const SpeedProfile& profile, double xq);

}  // namespace vsl::design

#endif  // VSL_SRC_DESIGN_KERNEL_SMOOTHING_H_
