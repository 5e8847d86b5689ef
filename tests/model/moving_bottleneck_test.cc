// Moving-bottleneck scheme (Chalons, Delle Monache & Goatin 2017) against the exact
// constrained Riemann solutions of the paper (Definition "Riemann Solution").
#include "src/model/moving_bottleneck.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "src/model/flux.h"
#include "src/model/riemann.h"
#include "tests/model/test_util.h"

namespace vsl::model {
namespace {

using testing::RiemannResult;
using testing::RiemannRun;
using testing::RunRiemann;

struct Convergence {
  RiemannResult coarse, fine;
  ConstrainedRiemannSolution exact;
};

Convergence RunBoth(RiemannRun r, int coarse_cells, int fine_cells) {
  Convergence c;
  c.exact = SolveConstrainedRiemann(r.rho_l, r.rho_r, r.gamma_l, r.gamma_r, r.rho_max, r.av_speed,
                                    r.alpha);
  auto exact = [&](double xi) { return c.exact.Sample(xi); };
  r.with_av = true;
  r.cells = coarse_cells;
  c.coarse = RunRiemann(r, exact);
  r.cells = fine_cells;
  c.fine = RunRiemann(r, exact);
  std::printf("case %d: rel L1 %.5f (%d cells) %.5f (%d cells); AV %.6f vs %.6f\n", c.exact.case_id,
              c.coarse.rel_l1, coarse_cells, c.fine.rel_l1, fine_cells, c.fine.av_position,
              r.x0 + c.exact.av_speed * r.t_end);
  return c;
}

TEST(MovingBottleneckTest, NormalizedNonClassicalStates) {
  EXPECT_NEAR(RhoHat(1.0, 1.0, 0.6, 0.3), 0.571359, 1e-6);
  EXPECT_NEAR(RhoCheck(1.0, 1.0, 0.6, 0.3), 0.128641, 1e-6);
  const ConstrainedRiemannSolution s = SolveConstrainedRiemann(0.4, 0.4, 1, 1, 1, 0.3, 0.6);
  EXPECT_EQ(s.case_id, 1);
  EXPECT_NEAR(s.Sample(0.3 - 1e-9), 0.571359, 1e-6);
  EXPECT_NEAR(s.Sample(0.3 + 1e-9), 0.128641, 1e-6);
}

TEST(MovingBottleneckTest, NonClassicalNormalizedConverges) {
  RiemannRun r;
  r.rho_l = r.rho_r = 0.4;
  r.t_end = 0.5;
  r.x0 = 0.3;
  const Convergence c = RunBoth(r, 200, 800);
  ASSERT_EQ(c.exact.case_id, 1);
  EXPECT_LT(c.coarse.rel_l1, 0.03);
  EXPECT_LT(c.fine.rel_l1, 0.6 * c.coarse.rel_l1);
  EXPECT_NEAR(c.fine.av_position, r.x0 + 0.3 * r.t_end, 2.0 / 800);
  // Sharp non-classical shock: the cells next to the AV hold rho_hat / rho_chk.
  EXPECT_DOUBLE_EQ(c.fine.av_speed, 0.3);
}

TEST(MovingBottleneckTest, NonClassicalPhysicalCaseFromNotes) {
  RiemannRun r;
  r.length_m = 3000.0;
  r.x0 = 1000.0;
  r.rho_max = 0.4;
  r.gamma_l = r.gamma_r = 30.0;
  r.rho_l = r.rho_r = 0.16;
  r.av_speed = 9.0;
  r.alpha = 0.6;
  r.t_end = 60.0;
  const Convergence c = RunBoth(r, 400, 1600);
  ASSERT_EQ(c.exact.case_id, 1);
  EXPECT_LT(c.coarse.rel_l1, 0.01);
  EXPECT_LT(c.fine.rel_l1, 0.6 * c.coarse.rel_l1);
  EXPECT_NEAR(c.fine.av_position, 1000.0 + 9.0 * 60.0, 2.0 * 3000.0 / 1600);
}

TEST(MovingBottleneckTest, ZeroFluxAvHoldsItsPlatoon) {
  // alpha = 0 (envs AvOptions::passing = false: nobody passes, one lane). F_0 = 0, so the
  // shock joins rho_hat = rho_max (1 - V / gamma) = 0.7 behind the AV to vacuum ahead of it.
  // From uniform 0.1 at V = 0.3 (gamma = rho_max = 1, f = rho (1 - rho)), exactly: a shock
  // 0.1 | 0.7 at (f(0.7) - f(0.1)) / 0.6 = 0.2, the AV at 0.3, vacuum ahead of it up to the
  // shock 0 | 0.1 at f(0.1) / 0.1 = 0.9. The platoon gains 0.06 t, the road ahead loses it.
  RiemannRun r;
  r.rho_l = r.rho_r = 0.1;
  r.x0 = 0.2;
  r.t_end = 0.5;
  r.alpha = 0.0;
  auto exact = [](double xi) {
    if (xi < 0.2) return 0.1;
    if (xi < 0.3) return 0.7;
    if (xi < 0.9) return 0.0;
    return 0.1;
  };
  r.with_av = true;
  r.cells = 200;
  const RiemannResult coarse = RunRiemann(r, exact);
  r.cells = 800;
  const RiemannResult fine = RunRiemann(r, exact);
  EXPECT_LT(coarse.rel_l1, 0.05);
  EXPECT_LT(fine.rel_l1, 0.6 * coarse.rel_l1);
  EXPECT_NEAR(fine.av_position, 0.2 + 0.3 * 0.5, 2.0 / 800);
  // Nothing crosses the AV: the vehicles ahead of its cell at the end, plus those that left
  // the road, are the 0.1 x (1 - 0.2) that were ahead of it at the start (up to the cell
  // that holds the jump, which the scheme moves with the AV).
  const double dx = 1.0 / 800;
  const int cell = static_cast<int>(fine.av_position / dx);
  double ahead = 0.0;
  for (int j = cell + 1; j < 800; ++j) ahead += fine.data.rho[j] * dx;
  EXPECT_GT(fine.data.cum_outflow_veh, 0.0);
  EXPECT_NEAR(ahead + fine.data.cum_outflow_veh, 0.1 * (1.0 - 0.2), 0.7 * dx);
  // With alpha = 0.6 the same traffic is not held: f(0.1) - 0.3 x 0.1 = 0.06 < F_0.6, so
  // the AV constrains nothing and the road ahead keeps gaining vehicles from behind it.
  r.alpha = 0.6;
  const RiemannResult passing = RunRiemann(r, [](double) { return 0.1; });
  double ahead_p = 0.0;
  for (int j = cell + 1; j < 800; ++j) ahead_p += passing.data.rho[j] * dx;
  EXPECT_GT(ahead_p + passing.data.cum_outflow_veh, 0.1 * (1.0 - 0.2) + 0.01);
}

TEST(MovingBottleneckTest, IsolatedNonClassicalShockStaysSharp) {
  // Initial data = the non-classical shock itself: the scheme moves it at V without
  // smearing; only the cell holding the jump differs from the exact solution.
  RiemannRun r;
  r.rho_l = RhoHat(1, 1, 0.6, 0.3);
  r.rho_r = RhoCheck(1, 1, 0.6, 0.3);
  r.x0 = 0.3;
  r.t_end = 0.5;
  const Convergence c = RunBoth(r, 200, 800);
  ASSERT_EQ(c.exact.case_id, 1);
  const double jump = r.rho_l - r.rho_r;
  EXPECT_LT(c.coarse.l1, 1.01 * jump / 200);
  EXPECT_LT(c.fine.l1, 1.01 * jump / 800);
  int off = 0;
  for (size_t j = 0; j < c.fine.data.rho.size(); ++j) {
    const double x = (j + 0.5) / 800.0;
    if (std::abs(c.fine.data.rho[j] - c.exact.Sample((x - r.x0) / r.t_end)) > 1e-9) ++off;
  }
  EXPECT_LE(off, 1);
}

TEST(MovingBottleneckTest, ClassicalAvAtMaxSpeedConverges) {
  RiemannRun r;
  r.rho_l = 0.1;
  r.rho_r = 0.1;
  r.x0 = 0.3;
  r.t_end = 0.4;
  const Convergence c = RunBoth(r, 200, 800);
  ASSERT_EQ(c.exact.case_id, 2);
  EXPECT_LT(c.fine.rel_l1, 1e-12);  // constant state stays constant
  EXPECT_NEAR(c.fine.av_position, r.x0 + 0.3 * r.t_end, 1e-9);
}

TEST(MovingBottleneckTest, NonClassicalWithRarefactionConverges) {
  // Congested platoon behind the AV: a rarefaction upstream plus the non-classical shock.
  RiemannRun r;
  r.rho_l = 0.3;
  r.rho_r = 0.05;
  r.x0 = 0.3;
  r.t_end = 0.4;
  const Convergence c = RunBoth(r, 200, 800);
  ASSERT_EQ(c.exact.case_id, 1);
  EXPECT_LT(c.coarse.rel_l1, 0.03);
  EXPECT_LT(c.fine.rel_l1, 0.6 * c.coarse.rel_l1);
  EXPECT_NEAR(c.fine.av_position, r.x0 + 0.3 * r.t_end, 2.0 / 800);
}

TEST(MovingBottleneckTest, ClassicalShockWithAvAtMaxSpeedConverges) {
  // A shock runs ahead at 0.85; the AV behind it in light traffic keeps V (case 2).
  RiemannRun r;
  r.rho_l = 0.05;
  r.rho_r = 0.1;
  r.x0 = 0.3;
  r.t_end = 0.4;
  const Convergence c = RunBoth(r, 200, 800);
  ASSERT_EQ(c.exact.case_id, 2);
  EXPECT_GT(c.coarse.rel_l1, 0.0);
  EXPECT_LT(c.fine.rel_l1, 0.6 * c.coarse.rel_l1);
  EXPECT_NEAR(c.fine.av_position, r.x0 + 0.3 * r.t_end, 1e-9);
}

TEST(MovingBottleneckTest, AvSlowedByTrafficConverges) {
  // Congested traffic moving at v(0.8) = 0.2 < V; a shock at speed -0.3 upstream.
  RiemannRun r;
  r.rho_l = 0.5;
  r.rho_r = 0.8;
  r.x0 = 0.5;
  r.t_end = 0.4;
  const Convergence c = RunBoth(r, 200, 800);
  ASSERT_EQ(c.exact.case_id, 3);
  EXPECT_DOUBLE_EQ(c.exact.av_speed, 0.2);
  EXPECT_LT(c.fine.rel_l1, 0.6 * c.coarse.rel_l1);
  EXPECT_NEAR(c.fine.av_position, r.x0 + 0.2 * r.t_end, 2.0 / 800);
}

// One-lane car-following law (flux.h, CarFollowingAlpha), on the FD `vsl calibrate` fitted to
// the one-lane microsimulation (configs/onelane.toml): the non-classical shock's downstream
// state carries exactly the car-following flow w / (s + w T), at the same relative flux as
// its upstream state.
constexpr double kGamma1 = 31.7512, kRhoMax1 = 0.0874373, kJam1 = 7.78199, kHeadway1 = 1.1108;

TEST(MovingBottleneckTest, CarFollowingLawPassesTheCarFollowingFlow) {
  for (double w : {0.5, 1.0, 2.0, 5.0, 8.0, 10.0}) {
    const double a = CarFollowingAlpha(kGamma1, kRhoMax1, kJam1, kHeadway1, w);
    ASSERT_GT(a, 0.0) << w;
    ASSERT_LT(a, 1.0) << w;
    const double q = w / (kJam1 + w * kHeadway1);
    const double chk = RhoCheck(kGamma1, kRhoMax1, a, w), hat = RhoHat(kGamma1, kRhoMax1, a, w);
    EXPECT_NEAR(Flux(kGamma1, kRhoMax1, chk), q, 1e-12 * q) << w;
    EXPECT_NEAR(Flux(kGamma1, kRhoMax1, hat) - w * hat, Flux(kGamma1, kRhoMax1, chk) - w * chk,
                1e-12)
        << w;
    EXPECT_LT(chk, hat);
  }
  // In the table calibrate prints: 720, 1350 and 1906 veh/h at 2, 5 and 10 m/s.
  EXPECT_NEAR(3600.0 * CarFollowingFlow(kJam1, kHeadway1, 2.0), 720.0, 1.0);
  EXPECT_NEAR(3600.0 * CarFollowingFlow(kJam1, kHeadway1, 5.0), 1350.0, 1.0);
  EXPECT_NEAR(3600.0 * CarFollowingFlow(kJam1, kHeadway1, 10.0), 1906.0, 1.0);
}

TEST(MovingBottleneckTest, CarFollowingLawLimits) {
  // A stopped AV blocks the lane: alpha 0, F = 0, upstream jam.
  EXPECT_EQ(CarFollowingAlpha(kGamma1, kRhoMax1, kJam1, kHeadway1, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(RhoHat(kGamma1, kRhoMax1, 0.0, 0.0), kRhoMax1);
  // Fast AVs: q_cf at or above the tangent state's flux constrains nothing (alpha 1), and at
  // or above the limit as well.
  EXPECT_EQ(CarFollowingAlpha(kGamma1, kRhoMax1, kJam1, kHeadway1, 20.0), 1.0);
  EXPECT_EQ(CarFollowingAlpha(kGamma1, kRhoMax1, kJam1, kHeadway1, kGamma1), 1.0);
  EXPECT_EQ(CarFollowingAlpha(kGamma1, kRhoMax1, kJam1, kHeadway1, 40.0), 1.0);
  // Opposite to the alpha law: the flow let through grows with w while the law binds.
  double prev = 0.0;
  for (double w = 0.25; w < 12.0; w += 0.25) {
    const double a = CarFollowingAlpha(kGamma1, kRhoMax1, kJam1, kHeadway1, w);
    const double q = Flux(kGamma1, kRhoMax1, RhoCheck(kGamma1, kRhoMax1, a, w));
    EXPECT_GT(q, prev) << w;
    prev = q;
  }
}

TEST(MovingBottleneckTest, CarFollowingAvIsTheAlphaShockAtAlphaCf) {
  // The scheme with the one-lane law is the scheme with alpha = alpha_cf(V) (same bits),
  // and it converges to that constrained Riemann solution, whose state just ahead of the
  // AV carries q_cf(V).
  RiemannRun r;
  r.length_m = 4000.0;
  r.x0 = 1500.0;
  r.rho_max = kRhoMax1;
  r.gamma_l = r.gamma_r = kGamma1;
  r.rho_l = r.rho_r = 0.03;  // 0.71 veh/s at 23 m/s: more than the AV at 5 m/s lets through
  r.av_speed = 5.0;
  r.t_end = 120.0;
  r.cells = 800;
  r.law = AvLaw::kCarFollowing;
  r.jam_spacing_m = kJam1;
  r.time_headway_s = kHeadway1;
  r.with_av = true;
  const double a = CarFollowingAlpha(kGamma1, kRhoMax1, kJam1, kHeadway1, r.av_speed);
  const ConstrainedRiemannSolution exact =
      SolveConstrainedRiemann(r.rho_l, r.rho_r, r.gamma_l, r.gamma_r, r.rho_max, r.av_speed, a);
  ASSERT_EQ(exact.case_id, 1);
  EXPECT_NEAR(Flux(kGamma1, kRhoMax1, exact.rho_chk), CarFollowingFlow(kJam1, kHeadway1, 5.0),
              1e-12);
  auto sample = [&](double xi) { return exact.Sample(xi); };
  const RiemannResult cf = RunRiemann(r, sample);
  RiemannRun ra = r;
  ra.law = AvLaw::kAlpha;
  ra.alpha = a;
  const RiemannResult al = RunRiemann(ra, sample);
  ASSERT_EQ(cf.data.rho.size(), al.data.rho.size());
  for (size_t j = 0; j < cf.data.rho.size(); ++j) ASSERT_EQ(cf.data.rho[j], al.data.rho[j]) << j;
  EXPECT_EQ(cf.av_position, al.av_position);
  EXPECT_LT(cf.rel_l1, 0.02);
  EXPECT_NEAR(cf.av_position, r.x0 + 5.0 * r.t_end, 2.0 * r.length_m / r.cells);
  // Sharp: the cells just ahead of the AV hold rho_chk (to round-off).
  const int j_av = static_cast<int>(cf.av_position / (r.length_m / r.cells));
  EXPECT_NEAR(cf.data.rho[j_av + 2], exact.rho_chk, 1e-9);
  EXPECT_NEAR(cf.data.rho[j_av - 2], exact.rho_hat, 1e-9);
}

}  // namespace
}  // namespace vsl::model
