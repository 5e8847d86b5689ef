// Exact Riemann solutions (riemann.h) and the Godunov scheme against them: L1 errors at two
// resolutions must be small and shrink.
#include "src/model/riemann.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "src/model/flux.h"
#include "tests/model/test_util.h"

namespace vsl::model {
namespace {

using testing::RiemannResult;
using testing::RiemannRun;
using testing::RunRiemann;

struct Pair {
  RiemannResult coarse, fine;
};

Pair RunClassical(RiemannRun r, const char* name) {
  const RiemannSolution s = SolveRiemann(r.rho_l, r.rho_r, r.gamma_l, r.gamma_r, r.rho_max);
  auto exact = [&](double xi) { return s.Sample(xi); };
  Pair p;
  r.cells = 200;
  p.coarse = RunRiemann(r, exact);
  r.cells = 800;
  p.fine = RunRiemann(r, exact);
  std::printf("%s: L1 %.3e (200 cells) %.3e (800 cells), rel %.4f -> %.4f\n", name, p.coarse.l1,
              p.fine.l1, p.coarse.rel_l1, p.fine.rel_l1);
  return p;
}

TEST(RiemannTest, ClassicalShockSpeed) {
  // Rankine-Hugoniot: s = gamma (1 - (rho_l + rho_r) / rho_max) = 0.2.
  EXPECT_DOUBLE_EQ(SampleClassicalRiemann(1, 1, 0.2, 0.6, 0.199), 0.2);
  EXPECT_DOUBLE_EQ(SampleClassicalRiemann(1, 1, 0.2, 0.6, 0.201), 0.6);
}

TEST(RiemannTest, RarefactionFan) {
  EXPECT_DOUBLE_EQ(SampleClassicalRiemann(1, 1, 0.8, 0.1, -0.7), 0.8);
  EXPECT_DOUBLE_EQ(SampleClassicalRiemann(1, 1, 0.8, 0.1, 0.0), 0.5);
  EXPECT_DOUBLE_EQ(SampleClassicalRiemann(1, 1, 0.8, 0.1, 0.9), 0.1);
  EXPECT_NEAR(SampleClassicalRiemann(2, 1, 0.8, 0.1, 0.4), 0.4, 1e-15);
}

TEST(RiemannTest, EqualGammaMatchesClassical) {
  const double states[] = {0.0, 0.1, 0.3, 0.5, 0.7, 0.95};
  for (double l : states) {
    for (double r : states) {
      const RiemannSolution s = SolveRiemann(l, r, 1.0, 1.0, 1.0);
      for (double xi = -1.2; xi <= 1.2; xi += 0.01) {
        EXPECT_NEAR(s.Sample(xi), SampleClassicalRiemann(1, 1, l, r, xi), 1e-12)
            << l << " " << r << " " << xi;
      }
    }
  }
}

TEST(RiemannTest, GammaJumpTracesCarryTheInterfaceFlux) {
  const double states[] = {0.05, 0.3, 0.5, 0.7, 0.95};
  for (double l : states) {
    for (double r : states) {
      for (double gr : {0.5, 2.0}) {
        const RiemannSolution s = SolveRiemann(l, r, 1.0, gr, 1.0);
        EXPECT_DOUBLE_EQ(s.flux, GodunovFlux(1.0, l, gr, r, 1.0));
        EXPECT_NEAR(Flux(1.0, 1.0, s.rho_minus), s.flux, 1e-12);
        EXPECT_NEAR(Flux(gr, 1.0, s.rho_plus), s.flux, 1e-12);
        // Waves leave the interface: none enters x = 0 from either side.
        EXPECT_NEAR(s.Sample(-1e-12), s.rho_minus, 1e-9);
        EXPECT_NEAR(s.Sample(1e-12), s.rho_plus, 1e-9);
      }
    }
  }
}

TEST(RiemannTest, GodunovShockConverges) {
  RiemannRun r;
  r.rho_l = 0.2;
  r.rho_r = 0.6;
  const Pair p = RunClassical(r, "shock");
  EXPECT_LT(p.coarse.rel_l1, 0.02);
  EXPECT_LT(p.fine.l1, 0.5 * p.coarse.l1);
}

TEST(RiemannTest, GodunovTransonicRarefactionConverges) {
  RiemannRun r;
  r.rho_l = 0.8;
  r.rho_r = 0.1;
  r.t_end = 0.25;
  const Pair p = RunClassical(r, "transonic rarefaction");
  EXPECT_LT(p.coarse.rel_l1, 0.03);
  EXPECT_LT(p.fine.l1, 0.6 * p.coarse.l1);
}

TEST(RiemannTest, SpeedLimitDropDemandLimitedConverges) {
  // q = D_L = 0.09 < S_R: rho_L passes unchanged, a rarefaction runs downstream.
  RiemannRun r;
  r.rho_l = 0.1;
  r.rho_r = 0.1;
  r.gamma_r = 0.5;
  const RiemannSolution s = SolveRiemann(r.rho_l, r.rho_r, r.gamma_l, r.gamma_r, r.rho_max);
  EXPECT_DOUBLE_EQ(s.flux, Demand(1.0, 1.0, 0.1));
  EXPECT_DOUBLE_EQ(s.rho_minus, 0.1);
  const Pair p = RunClassical(r, "speed-limit jump, demand-limited");
  EXPECT_LT(p.coarse.rel_l1, 0.03);
  EXPECT_LT(p.fine.l1, 0.6 * p.coarse.l1);
}

TEST(RiemannTest, SpeedLimitDropSupplyLimitedConverges) {
  // q = capacity of the slow side: a queue (shock) upstream, a transonic fan downstream.
  RiemannRun r;
  r.rho_l = 0.3;
  r.rho_r = 0.1;
  r.gamma_r = 0.5;
  const RiemannSolution s = SolveRiemann(r.rho_l, r.rho_r, r.gamma_l, r.gamma_r, r.rho_max);
  EXPECT_DOUBLE_EQ(s.flux, Capacity(0.5, 1.0));
  EXPECT_GT(s.rho_minus, 0.5);
  EXPECT_DOUBLE_EQ(s.rho_plus, 0.5);
  const Pair p = RunClassical(r, "speed-limit jump, supply-limited");
  EXPECT_LT(p.coarse.rel_l1, 0.03);
  EXPECT_LT(p.fine.l1, 0.6 * p.coarse.l1);
}

TEST(RiemannTest, ConstrainedSolverCases) {
  EXPECT_EQ(SolveConstrainedRiemann(0.4, 0.4, 1, 1, 1, 0.3, 0.6).case_id, 1);
  EXPECT_EQ(SolveConstrainedRiemann(0.1, 0.1, 1, 1, 1, 0.3, 0.6).case_id, 2);
  const ConstrainedRiemannSolution c3 = SolveConstrainedRiemann(0.8, 0.8, 1, 1, 1, 0.3, 0.6);
  EXPECT_EQ(c3.case_id, 3);
  EXPECT_DOUBLE_EQ(c3.av_speed, Speed(1, 1, 0.8));
  // Case 1 conserves: f(hat) - V hat = f(chk) - V chk = F_alpha.
  const ConstrainedRiemannSolution c1 = SolveConstrainedRiemann(0.4, 0.4, 1, 1, 1, 0.3, 0.6);
  EXPECT_NEAR(Flux(1, 1, c1.rho_hat) - 0.3 * c1.rho_hat, ConstraintFlux(1, 1, 0.6, 0.3), 1e-15);
  EXPECT_NEAR(Flux(1, 1, c1.rho_chk) - 0.3 * c1.rho_chk, ConstraintFlux(1, 1, 0.6, 0.3), 1e-15);
}

}  // namespace
}  // namespace vsl::model
