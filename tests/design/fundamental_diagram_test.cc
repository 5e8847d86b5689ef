#include "src/design/fundamental_diagram.h"

#include <gtest/gtest.h>

#include <cmath>

#include "src/model/flux.h"
#include "src/util/input_error.h"

namespace vsl::design {
namespace {

TEST(GreenshieldsFd, MatchesModelFluxAndRoundTrips) {
  const GreenshieldsFd fd{30.0, 0.4};
  EXPECT_DOUBLE_EQ(fd.Speed(0.1), model::Speed(30.0, 0.4, 0.1));
  EXPECT_DOUBLE_EQ(fd.Speed(0.1), 22.5);
  EXPECT_DOUBLE_EQ(fd.Flux(0.2), 3.0);
  for (double rho : {0.0, 0.05, 0.2, 0.37, 0.4}) {
    EXPECT_NEAR(fd.Density(fd.Speed(rho)), rho, 1e-12);
  }
  EXPECT_DOUBLE_EQ(fd.Density(40.0), 0.0);  // above gamma: clamped
  EXPECT_DOUBLE_EQ(fd.Density(-1.0), 0.4);
  const std::vector<double> rho = fd.DensityFromSpeed({30.0, 15.0, 0.0});
  EXPECT_DOUBLE_EQ(rho[0], 0.0);
  EXPECT_DOUBLE_EQ(rho[1], 0.2);
  EXPECT_DOUBLE_EQ(rho[2], 0.4);
}

TEST(GreenshieldsFd, ValidateNamesTheField) {
  EXPECT_NO_THROW((GreenshieldsFd{30.0, 0.4}.Validate()));
  try {
    GreenshieldsFd{0.0, 0.4}.Validate("planner.fd");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("planner.fd.gamma_mps"), std::string::npos);
  }
  EXPECT_THROW((GreenshieldsFd{30.0, -0.1}.Validate()), InputError);
  EXPECT_THROW((GreenshieldsFd{30.0, std::nan("")}.Validate()), InputError);
}

std::vector<double> Densities() {
  std::vector<double> r;
  for (int i = 0; i <= 40; ++i) r.push_back(0.009 * i);
  return r;
}

TEST(FdCalibration, RecoversExactParametersFromSpeed) {
  const GreenshieldsFd truth{27.0, 0.35};
  std::vector<double> rho = Densities(), v;
  for (double r : rho) v.push_back(truth.Speed(r));
  const FdFit fit = FitGreenshieldsFromSpeed(rho, v);
  EXPECT_NEAR(fit.fd.gamma_mps, 27.0, 1e-9);
  EXPECT_NEAR(fit.fd.rho_max_veh_per_m, 0.35, 1e-9);
  EXPECT_NEAR(fit.rmse, 0.0, 1e-9);
  EXPECT_EQ(fit.samples, rho.size());
}

TEST(FdCalibration, RecoversExactParametersFromFlow) {
  const GreenshieldsFd truth{31.0, 0.42};
  std::vector<double> rho = Densities(), q;
  for (double r : rho) q.push_back(truth.Flux(r));
  const FdFit fit = FitGreenshieldsFromFlow(rho, q);
  EXPECT_NEAR(fit.fd.gamma_mps, 31.0, 1e-9);
  EXPECT_NEAR(fit.fd.rho_max_veh_per_m, 0.42, 1e-9);
  EXPECT_NEAR(fit.rmse, 0.0, 1e-9);
}

TEST(FdCalibration, NoisySamplesGiveCloseFitAndTheResidual) {
  const GreenshieldsFd truth{30.0, 0.4};
  std::vector<double> rho = Densities(), v, q;
  double ss_v = 0.0;
  for (std::size_t i = 0; i < rho.size(); ++i) {
    const double e = 0.5 * std::sin(1.7 * i);  // deterministic zero-mean-ish noise
    v.push_back(truth.Speed(rho[i]) + e);
    q.push_back(truth.Flux(rho[i]) + 0.02 * e);
    ss_v += e * e;
  }
  const FdFit fv = FitGreenshieldsFromSpeed(rho, v);
  EXPECT_NEAR(fv.fd.gamma_mps, 30.0, 0.5);
  EXPECT_NEAR(fv.fd.rho_max_veh_per_m, 0.4, 0.01);
  EXPECT_GT(fv.rmse, 0.0);
  // Least squares cannot do worse than the true parameters on the same samples.
  EXPECT_LE(fv.rmse, std::sqrt(ss_v / rho.size()) + 1e-12);
  const FdFit fq = FitGreenshieldsFromFlow(rho, q);
  EXPECT_NEAR(fq.fd.gamma_mps, 30.0, 0.5);
  EXPECT_NEAR(fq.fd.rho_max_veh_per_m, 0.4, 0.01);
  EXPECT_GT(fq.rmse, 0.0);
}

TEST(FdCalibration, RejectsDegenerateInput) {
  EXPECT_THROW(FitGreenshieldsFromSpeed({0.1}, {20.0}), InputError);
  EXPECT_THROW(FitGreenshieldsFromSpeed({0.1, 0.2}, {20.0}), InputError);
  EXPECT_THROW(FitGreenshieldsFromSpeed({0.1, 0.1, 0.1}, {20.0, 21.0, 19.0}), InputError);
  EXPECT_THROW(FitGreenshieldsFromSpeed({0.1, 0.2}, {10.0, 20.0}), InputError);  // slope>0
  EXPECT_THROW(FitGreenshieldsFromSpeed({0.1, -0.2}, {20.0, 10.0}), InputError);
  EXPECT_THROW(FitGreenshieldsFromSpeed({0.1, std::nan("")}, {20.0, 10.0}), InputError);
  EXPECT_THROW(FitGreenshieldsFromFlow({0.0, 0.0}, {0.0, 0.0}), InputError);
  EXPECT_THROW(FitGreenshieldsFromFlow({0.0, 0.2, 0.2}, {0.0, 3.0, 3.0}), InputError);
  EXPECT_THROW(FitGreenshieldsFromFlow({0.1, 0.2}, {1.0, 4.0}), InputError);  // convex
  EXPECT_THROW(FitGreenshieldsFromFlow({0.1, 0.2}, {1.0, INFINITY}), InputError);
}

}  // namespace
}  // namespace vsl::design
