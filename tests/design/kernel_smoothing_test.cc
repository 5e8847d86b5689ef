#include "src/design/kernel_smoothing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "src/util/input_error.h"

namespace vsl::design {
namespace {

KernelOptions Opts(KernelType k, double w, double sigma = 250.0) {
  KernelOptions o;
  o.kernel = k;
  o.window_m = w;
  o.sigma_m = sigma;
  o.Validate();
  return o;
}

// Independent reference for eq. desire_kernel: composite Simpson on a fine grid.
double Reference(const std::function<double(double)>& kernel, const SpeedProfile& p, double xa,
                 double w) {
  const double end = std::min(xa + w, p.back_x());
  if (end <= xa) return p(xa);
  const int n = 20000;
  const double h = (end - xa) / n;
  double num = 0.0, den = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double s = i * h;
    const double c = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    num += c * kernel(s) * p(xa + s);
    den += c * kernel(s);
  }
  return num / den;
}

TEST(KernelSmoothing, UniformOnPiecewiseLinearMatchesHandValues) {
  // v = 10 + 0.2 x on [0, 100], 30 after: eq. desire with w = 100.
  const SpeedProfile p({0.0, 100.0, 200.0}, {10.0, 30.0, 30.0});
  const KernelOptions o = Opts(KernelType::kUniform, 100.0);
  EXPECT_NEAR(SmoothSpeedAt(o, p, 0.0), 20.0, 1e-12);   // (1000 + 1000) / 100
  EXPECT_NEAR(SmoothSpeedAt(o, p, 50.0), 27.5, 1e-12);  // (1250 + 1500) / 100
  EXPECT_NEAR(SmoothSpeedAt(o, p, 100.0), 30.0, 1e-12);
  EXPECT_NEAR(SmoothSpeedAt(o, p, -50.0), 12.5, 1e-12);  // 500 (v_0 extrapolated) + 750
}

TEST(KernelSmoothing, WindowIsTruncatedAtTheEndOfTheData) {
  const SpeedProfile p({0.0, 100.0, 200.0}, {10.0, 30.0, 10.0});
  const KernelOptions o = Opts(KernelType::kUniform, 100.0);
  // [150, 250] is cut to [150, 200]: mean of 20 -> 10 is 15 (untruncated would be 12.5).
  EXPECT_NEAR(SmoothSpeedAt(o, p, 150.0), 15.0, 1e-12);
  EXPECT_NEAR(SmoothSpeedAt(o, p, 200.0), 10.0, 1e-12);
  EXPECT_NEAR(SmoothSpeedAt(o, p, 500.0), 10.0, 1e-12);
  // Smoothing only looks downstream: a drop ahead lowers the speed before it is reached.
  EXPECT_LT(SmoothSpeedAt(o, p, 90.0), p(90.0));
}

TEST(KernelSmoothing, AllKernelsPreserveConstants) {
  const SpeedProfile p({0.0, 300.0, 1000.0}, {17.0, 17.0, 17.0});
  for (KernelType k : {KernelType::kUniform, KernelType::kGaussian, KernelType::kTriangular,
                       KernelType::kQuartic}) {
    const KernelOptions o = Opts(k, 400.0, 150.0);
    for (double x : {-200.0, 0.0, 250.0, 700.0, 900.0, 999.0, 1200.0}) {
      EXPECT_NEAR(SmoothSpeedAt(o, p, x), 17.0, 1e-10) << KernelName(k) << " x=" << x;
    }
  }
}

TEST(KernelSmoothing, LinearProfileShiftsByTheKernelMean) {
  // v = 5 + 0.01 x over a long range: vbar(x) = v(x) + 0.01 * mean offset of K on [0, w].
  const SpeedProfile p({0.0, 10000.0}, {5.0, 105.0});
  const double w = 400.0, sigma = 200.0, x = 2000.0;
  const double v = 5.0 + 0.01 * x;
  EXPECT_NEAR(SmoothSpeedAt(Opts(KernelType::kUniform, w), p, x), v + 0.01 * w / 2, 1e-10);
  EXPECT_NEAR(SmoothSpeedAt(Opts(KernelType::kTriangular, w), p, x), v + 0.01 * w / 3, 1e-10);
  EXPECT_NEAR(SmoothSpeedAt(Opts(KernelType::kQuartic, w), p, x), v + 0.01 * 5 * w / 16, 1e-10);
  // Gaussian: mean = sigma^2 (1 - e^{-w^2/2s^2}) / (sigma sqrt(pi/2) erf(w / (s sqrt2))).
  const double m0 = sigma * std::sqrt(M_PI / 2) * std::erf(w / (sigma * std::sqrt(2.0)));
  const double m1 = sigma * sigma * (1 - std::exp(-w * w / (2 * sigma * sigma)));
  EXPECT_NEAR(m1 / m0, 144.557, 1e-3);  // hand value for w = 2 sigma = 400
  EXPECT_NEAR(SmoothSpeedAt(Opts(KernelType::kGaussian, w, sigma), p, x), v + 0.01 * m1 / m0,
              1e-10);
}

TEST(KernelSmoothing, ExactIntegrationMatchesQuadratureOnARaggedProfile) {
  const SpeedProfile p({0.0, 130.0, 170.0, 400.0, 410.0, 800.0, 1000.0},
                       {30.0, 28.0, 6.0, 7.0, 25.0, 29.0, 12.0});
  const double w = 350.0, sigma = 120.0;
  const std::function<double(double)> kernels[] = {
      [](double) { return 1.0; }, [&](double s) { return std::exp(-s * s / (2 * sigma * sigma)); },
      [&](double s) { return 1.0 - s / w; },
      [&](double s) { return std::pow(1.0 - (s / w) * (s / w), 2); }};
  const KernelType types[] = {KernelType::kUniform, KernelType::kGaussian, KernelType::kTriangular,
                              KernelType::kQuartic};
  for (int k = 0; k < 4; ++k) {
    const KernelOptions o = Opts(types[k], w, sigma);
    for (double x : {-100.0, 0.0, 55.0, 160.0, 405.0, 700.0, 900.0, 990.0}) {
      EXPECT_NEAR(SmoothSpeedAt(o, p, x), Reference(kernels[k], p, x, w), 1e-6)
          << KernelName(types[k]) << " x=" << x;
    }
  }
}

TEST(KernelSmoothing, VectorFormsAgreeForAnyQueryOrder) {
  const SpeedProfile p({0.0, 500.0, 520.0, 1000.0}, {30.0, 5.0, 8.0, 30.0});
  std::vector<double> xq;
  for (double x = -100.0; x <= 1100.0; x += 7.0) xq.push_back(x);  // ascending
  for (double x : {900.0, 0.0, 450.0, 1000.0, 999.0, -20.0, 510.0}) xq.push_back(x);
  for (KernelType k : {KernelType::kUniform, KernelType::kTriangular}) {
    const KernelOptions o = Opts(k, 300.0);
    const std::vector<double> out = SmoothSpeed(o, p, xq);
    ASSERT_EQ(out.size(), xq.size());
    for (std::size_t i = 0; i < xq.size(); ++i) {
      EXPECT_NEAR(out[i], SmoothSpeedAt(o, p, xq[i]), 1e-12) << xq[i];
    }
  }
}

TEST(KernelSmoothing, OptionsValidateAndParse) {
  KernelOptions o;
  EXPECT_NO_THROW(o.Validate());
  o.window_m = 0.0;
  EXPECT_THROW(o.Validate(), InputError);
  o.window_m = std::nan("");
  EXPECT_THROW(o.Validate(), InputError);
  o = KernelOptions{};
  o.kernel = KernelType::kGaussian;
  o.sigma_m = -1.0;
  try {
    o.Validate("smoothing");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("smoothing.sigma_m"), std::string::npos);
  }
  o.kernel = KernelType::kUniform;  // sigma unused by the uniform kernel
  EXPECT_NO_THROW(o.Validate());
  EXPECT_EQ(ParseKernel("quartic"), KernelType::kQuartic);
  EXPECT_EQ(ParseKernel(KernelName(KernelType::kGaussian)), KernelType::kGaussian);
  EXPECT_THROW(ParseKernel("epanechnikov"), InputError);
}

}  // namespace
}  // namespace vsl::design
