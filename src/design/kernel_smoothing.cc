#include "src/design/kernel_smoothing.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "src/util/input_error.h"

namespace vsl::design {
namespace {

constexpr double kSqrtHalfPi = 1.2533141373155002512;  // sqrt(pi / 2)
constexpr double kSqrt2 = 1.4142135623730950488;

// Primitives P0(s) = int K, P1(s) = int s K of the one-sided kernels (header table), so
// that int_{s0}^{s1} K(s) (alpha + beta s) ds = alpha [P0] + beta [P1] exactly.
struct Moments {
  Moments(KernelType k, double window, double sd)
      : kernel(k), inv_w(1.0 / window), sigma(sd), inv_sigma_sqrt2(1.0 / (sd * kSqrt2)) {}
  KernelType kernel;
  double inv_w;
  double sigma;
  double inv_sigma_sqrt2;
  double P0(double s) const {
    switch (kernel) {
      case KernelType::kUniform:
        return s;
      case KernelType::kTriangular:
        return s - 0.5 * s * s * inv_w;
      case KernelType::kQuartic: {
        const double u2 = (s * inv_w) * (s * inv_w);
        return s * (1.0 - 2.0 * u2 / 3.0 + u2 * u2 / 5.0);
      }
      case KernelType::kGaussian:
        return sigma * kSqrtHalfPi * std::erf(s * inv_sigma_sqrt2);
    }
    return s;
  }
  double P1(double s) const {
    switch (kernel) {
      case KernelType::kUniform:
        return 0.5 * s * s;
      case KernelType::kTriangular:
        return s * s * (0.5 - s * inv_w / 3.0);
      case KernelType::kQuartic: {
        const double u2 = (s * inv_w) * (s * inv_w);
        return s * s * (0.5 - 0.5 * u2 + u2 * u2 / 6.0);
      }
      case KernelType::kGaussian: {
        const double u = s * inv_sigma_sqrt2;
        return -sigma * sigma * std::exp(-u * u);
      }
    }
    return 0.5 * s * s;
  }
};

}  // namespace

const char* KernelName(KernelType k) {
  switch (k) {
    case KernelType::kUniform:
      return "uniform";
    case KernelType::kGaussian:
      return "gaussian";
    case KernelType::kTriangular:
      return "triangular";
    case KernelType::kQuartic:
      return "quartic";
  }
  return "uniform";
}

KernelType ParseKernel(const std::string& name, const std::string& key) {
  for (KernelType k : {KernelType::kUniform, KernelType::kGaussian, KernelType::kTriangular,
                       KernelType::kQuartic}) {
    if (name == KernelName(k)) return k;
  }
  throw InputError(key + ": unknown kernel \"" + name +
                   "\" (expected uniform, gaussian, triangular or quartic)");
}

void KernelOptions::Validate(const std::string& prefix) const {
  if (!(std::isfinite(window_m) && window_m > 0.0))
    FailOption(prefix, "window_m", window_m, "finite and > 0");
  if (kernel == KernelType::kGaussian && !(std::isfinite(sigma_m) && sigma_m > 0.0))
    FailOption(prefix, "sigma_m", sigma_m, "finite and > 0 for the gaussian kernel");
}

double SmoothSpeedAt(const KernelOptions& opts, const SpeedProfile& p, double xa) {
  const std::vector<double>& x = p.x();
  const std::vector<double>& v = p.v();
  const double x_last = x.back();
  if (xa >= x_last) return v.back();
  // Window truncated to the data range downstream (header).
  const double end = std::min(xa + opts.window_m, x_last);
  const double len = end - xa;
  if (len <= 1e-12 * opts.window_m) return p(xa);
  if (opts.kernel == KernelType::kUniform) return p.Integral(xa, end) / len;  // eq. desire

  // eq. desire_kernel: sum over the linear pieces of v inside [xa, end]. The primitives
  // are evaluated once per breakpoint (shared by the two pieces that meet there).
  const Moments m{opts.kernel, opts.window_m, opts.sigma_m};
  const double p0_start = m.P0(0.0);
  double p0_lo = p0_start, p1_lo = m.P1(0.0);
  double num = 0.0;
  auto add_piece = [&](double hi, double alpha, double beta) {
    const double s1 = hi - xa;
    const double p0 = m.P0(s1), p1 = m.P1(s1);
    num += alpha * (p0 - p0_lo) + beta * (p1 - p1_lo);
    p0_lo = p0;
    p1_lo = p1;
  };
  double lo = xa;
  if (lo < x.front()) {  // constant extrapolation v_0 upstream of the data
    lo = std::min(x.front(), end);
    add_piece(lo, v.front(), 0.0);
  }
  for (std::size_t k = p.Piece(lo); lo < end && k + 1 < x.size(); ++k) {
    const double hi = std::min(x[k + 1], end);
    if (hi > lo) {
      const double beta = (v[k + 1] - v[k]) / (x[k + 1] - x[k]);
      // v(x) = v_k + beta (x - x_k) = alpha + beta s with s = x - xa.
      add_piece(hi, v[k] + beta * (xa - x[k]), beta);
      lo = hi;
    }
  }
  return num / (p0_lo - p0_start);  // denominator: P0(len) - P0(0)
}

void SmoothSpeed(const KernelOptions& opts, const SpeedProfile& profile, const double* xq,
                 std::size_t nq, double* out) {
  if (opts.kernel != KernelType::kUniform || profile.size() < 2) {
    for (std::size_t i = 0; i < nq; ++i) out[i] = SmoothSpeedAt(opts, profile, xq[i]);
    return;
  }
  // Uniform kernel (eq. desire) on ascending queries: walk the piece indices of both
  // window ends forward instead of searching (falls back to a search when xq descends).
  const std::vector<double>& x = profile.x();
  const std::size_t last_piece = x.size() - 2;
  auto advance = [&](std::size_t k, double at) {
    while (k < last_piece && x[k + 1] <= at) ++k;
    return k;
  };
  std::size_t ka = 0, kb = 0;
  double prev = -std::numeric_limits<double>::infinity();
  const double x_last = x.back(), w = opts.window_m;
  for (std::size_t i = 0; i < nq; ++i) {
    const double xa = xq[i];
    if (xa >= x_last) {
      out[i] = profile.v().back();
      continue;
    }
    const double end = std::min(xa + w, x_last);
    const double len = end - xa;
    if (len <= 1e-12 * w) {
      out[i] = profile(xa);
      continue;
    }
    if (!(xa >= prev)) {
      ka = profile.Piece(xa);
      kb = profile.Piece(end);
    }
    prev = xa;
    ka = advance(ka, xa);
    kb = advance(kb, end);
    out[i] = (profile.PrimitiveInPiece(end, kb) - profile.PrimitiveInPiece(xa, ka)) / len;
  }
}

std::vector<double> SmoothSpeed(const KernelOptions& opts, const SpeedProfile& profile,
                                const std::vector<double>& xq) {
  std::vector<double> out(xq.size());
  SmoothSpeed(opts, profile, xq.data(), xq.size(), out.data());
  return out;
}

}  // namespace vsl::design
