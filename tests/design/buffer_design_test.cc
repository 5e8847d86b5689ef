#include "src/design/buffer_design.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "src/design/controllability.h"
#include "src/design/kernel_smoothing.h"
#include "src/design/profile.h"
#include "src/util/input_error.h"

namespace vsl::design {
namespace {

constexpr double kTol = 1e-3;

DesignOptions Options() {
  DesignOptions o;
  o.fd = GreenshieldsFd{30.0, 0.4};
  o.queue_density_veh_per_m = 0.1;
  o.decel_mps2 = 0.5;
  o.max_buffer_length_m = 5000.0;
  o.min_target_speed_mps = 2.0;
  o.solver_tolerance_m = 1e-6;
  o.Validate();
  return o;
}

std::vector<double> Grid(double dx, double length = 3000.0) {
  std::vector<double> x;
  for (int i = 0; i * dx <= length + 1e-9; ++i) x.push_back(i * dx);
  return x;
}

// Density from grid-point rule (grid of 1 m: a level change between two adjacent grid
// points is a 1 m linear ramp whose mass equals a sharp jump at the midpoint).
template <typename F>
std::vector<double> Density(const std::vector<double>& x, F f) {
  std::vector<double> r;
  for (double p : x) r.push_back(f(p));
  return r;
}

TEST(BufferLength, UniformQueueMatchesClosedForm) {
  // rho = q on [x_bn - L, x_bn], rho_0 upstream: for l > L the fixed point of eq. l_b is
  //   rho_b l = q L + rho_0 (l - L)  =>  l_b = (q - rho_0) L / (rho_b - rho_0)  (> L iff
  // rho_b < q). Grid points at q for x >= 2000, rho_0 for x <= 1999: L = 500.5.
  const auto x = Grid(1.0);
  const double x_bn = 2500.0, q = 0.3, L = 500.5;
  for (double rho0 : {0.0, 0.02}) {
    const auto rho = Density(x, [&](double p) { return p >= 2000.0 ? q : rho0; });
    for (double rho_b : {0.05, 0.1, 0.2}) {
      const BufferLength b =
          SolveBufferLength(x.data(), rho.data(), x.size(), x_bn, rho_b, 5000.0, 1e-9);
      const double expected = (q - rho0) * L / (rho_b - rho0);
      if (expected > x_bn) {  // root beyond the road start: clamped (q L / 0.05 = 3003)
        EXPECT_EQ(b.status, DesignStatus::kClampedToMax);
        EXPECT_DOUBLE_EQ(b.length_m, x_bn);
      } else {
        EXPECT_EQ(b.status, DesignStatus::kConverged);
        EXPECT_NEAR(b.length_m, expected, 1e-6) << rho0 << " " << rho_b;
        // The defining equality itself.
        EXPECT_NEAR(rho_b * b.length_m, QueueMass(x.data(), rho.data(), x.size(), x_bn, b.length_m),
                    1e-6);
      }
    }
    // rho_b >= q: only the trivial root.
    const BufferLength b0 =
        SolveBufferLength(x.data(), rho.data(), x.size(), x_bn, 0.35, 5000.0, 1e-9);
    EXPECT_EQ(b0.status, DesignStatus::kRhoBAboveQueue);
    EXPECT_EQ(b0.length_m, 0.0);
  }
}

TEST(BufferLength, TwoLevelQueueTakesTheFirstRoot) {
  const auto x = Grid(1.0);
  const double x_bn = 2500.0;
  // q1 = 0.3 over L1 = 500.5 (x >= 2000), then q2 over L2 = 500 (1500..1999), 0 upstream.
  {
    const auto rho = Density(x, [](double p) { return p >= 2000 ? 0.3 : p >= 1500 ? 0.15 : 0.0; });
    // rho_b = 0.2 > q2: g still < 0 at the end of level 2, root beyond it:
    // l = (q1 L1 + q2 L2) / rho_b.
    const BufferLength b =
        SolveBufferLength(x.data(), rho.data(), x.size(), x_bn, 0.2, 5000.0, 1e-9);
    EXPECT_EQ(b.status, DesignStatus::kConverged);
    EXPECT_NEAR(b.length_m, (0.3 * 500.5 + 0.15 * 500.0) / 0.2, 1e-6);
  }
  {
    // q2 = 0.1 over a long stretch (1000..1999): root inside level 2:
    // rho_b l = q1 L1 + q2 (l - L1)  =>  l = (q1 - q2) L1 / (rho_b - q2).
    const auto rho = Density(x, [](double p) { return p >= 2000 ? 0.3 : p >= 1000 ? 0.1 : 0.0; });
    const BufferLength b =
        SolveBufferLength(x.data(), rho.data(), x.size(), x_bn, 0.2, 5000.0, 1e-9);
    EXPECT_EQ(b.status, DesignStatus::kConverged);
    EXPECT_NEAR(b.length_m, (0.3 - 0.1) * 500.5 / (0.2 - 0.1), 1e-6);
  }
}

TEST(BufferLength, NoRootIsClampedToTheLimitOrTheGridStart) {
  const auto x = Grid(1.0);
  const auto rho = Density(x, [](double p) { return p >= 2000 ? 0.3 : 0.05; });
  // rho_b below the density everywhere: g < 0 on the whole road.
  BufferLength b = SolveBufferLength(x.data(), rho.data(), x.size(), 2500.0, 0.04, 1000.0, 1e-9);
  EXPECT_EQ(b.status, DesignStatus::kClampedToMax);
  EXPECT_DOUBLE_EQ(b.length_m, 1000.0);
  b = SolveBufferLength(x.data(), rho.data(), x.size(), 2500.0, 0.04, 1e6, 1e-9);
  EXPECT_EQ(b.status, DesignStatus::kClampedToMax);
  EXPECT_DOUBLE_EQ(b.length_m, 2500.0);  // x_bn - x_0
}

TEST(QueueArea, IsTheContinuousStretchAboveTheThreshold) {
  const auto x = Grid(10.0);
  const auto rho = Density(x, [](double p) {
    return p > 2500 ? 0.05 : p >= 1800 ? 0.3 : p >= 1000 ? 0.05 : 0.3;  // second queue upstream
  });
  // Threshold 0.1 crossed on [1790, 1800] where rho goes 0.05 -> 0.3: at 1790 + 10*0.05/0.25.
  EXPECT_NEAR(QueueStart(x.data(), rho.data(), x.size(), 2500.0, 0.1), 1792.0, 1e-9);
  EXPECT_DOUBLE_EQ(QueueStart(x.data(), rho.data(), x.size(), 2700.0, 0.1), 2700.0);
  EXPECT_DOUBLE_EQ(QueueStart(x.data(), rho.data(), x.size(), 500.0, 0.1), 0.0);
}

// A full scenario: free traffic 0.05 upstream, queue 0.3 on [1800, 2500], free downstream.
struct Scenario {
  std::vector<double> x, rho, raw, smooth;
  double x_bn = 2505.0;
};
Scenario MakeScenario(const DesignOptions& o, double dx = 10.0) {
  Scenario s;
  s.x = Grid(dx, 4000.0);
  s.rho = Density(s.x, [](double p) { return p > 2500 ? 0.05 : p >= 1800 ? 0.3 : 0.05; });
  for (double r : s.rho) s.raw.push_back(o.fd.Speed(r));
  KernelOptions k;
  k.window_m = 300.0;
  s.smooth = SmoothSpeed(k, SpeedProfile(s.x, s.raw), s.x);
  return s;
}

// The serial sweep CapDeceleration replaces: one square root after another.
void SerialCapDeceleration(const double* x, std::size_t hi, double a_d, double* u) {
  for (std::size_t i = hi > 0 ? hi - 1 : 0; i-- > 0;) {
    const double cap = std::sqrt(u[i + 1] * u[i + 1] + 2.0 * a_d * (x[i + 1] - x[i]));
    u[i] = std::min(u[i], cap);
  }
}

// The sweep with its caps computed ahead gives the serial sweep's bits, on profiles where
// the cap binds in runs (a queue entered faster than a_d allows, one point, none) and at
// every stretch end hi.
TEST(CapDeceleration, GivesTheSerialSweepsBits) {
  const std::size_t n = 101;
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = 100.0 * static_cast<double>(i) + 0.37 * (i % 3);
  std::vector<std::vector<double>> profiles;
  std::vector<double> queue(n), dip(n), flat(n, 29.0);
  for (std::size_t i = 0; i < n; ++i) {
    queue[i] = i < 60 ? 30.0 - 0.01 * i : (i < 80 ? 4.0 + 0.3 * (i % 7) : 25.0);
    dip[i] = 28.0 + 0.5 * std::sin(0.7 * i);
  }
  dip[50] = 1.5;  // one point far below its upstream neighbours
  profiles = {queue, dip, flat};
  int binding = 0;
  for (const std::vector<double>& p : profiles) {
    for (std::size_t hi :
         {std::size_t{0}, std::size_t{1}, std::size_t{2}, std::size_t{55}, std::size_t{75}, n}) {
      std::vector<double> ref = p, got = p;
      SerialCapDeceleration(x.data(), hi, 0.5, ref.data());
      CapDeceleration(x.data(), hi, 0.5, got.data());
      EXPECT_EQ(0, std::memcmp(ref.data(), got.data(), n * sizeof(double))) << "hi " << hi;
      for (std::size_t i = 0; i < n; ++i) binding += ref[i] != p[i];
    }
  }
  EXPECT_GT(binding, 20);  // the cap did bind, in runs
}

TEST(DesignTargetSpeed, BufferAndDecelerationAreaRespectTheRules) {
  const DesignOptions o = Options();
  const Scenario s = MakeScenario(o);
  const double rho_b = 0.15;
  const TargetDesign d = DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, rho_b);
  const DesignSummary& m = d.summary;
  ASSERT_EQ(m.status, DesignStatus::kConverged) << DesignStatusName(m.status);
  ASSERT_EQ(m.decel_status, DecelStatus::kConverged) << DecelStatusName(m.decel_status);
  EXPECT_DOUBLE_EQ(m.buffer_speed_mps, o.fd.Speed(rho_b));
  EXPECT_NEAR(m.buffer_start_m, m.x_bn_m - m.buffer_length_m, 1e-9);
  EXPECT_NEAR(m.decel_start_m, m.buffer_start_m - m.decel_length_m, 1e-9);
  EXPECT_GT(m.buffer_length_m, 2505.0 - 1800.0);  // rho_b < queue density: longer buffer
  EXPECT_LT(m.queue_start_m, 1800.0);
  EXPECT_GT(m.queue_start_m, 1790.0);
  // eq. l_b holds.
  EXPECT_NEAR(rho_b * m.buffer_length_m,
              QueueMass(s.x.data(), s.rho.data(), s.x.size(), s.x_bn, m.buffer_length_m), 1e-4);
  // l_d equation holds: l_d = (vbar(x_s - l_d)^2 - u_b^2) / (2 a_d).
  const SpeedProfile vbar(s.x, s.smooth);
  const double v_meet = vbar(m.decel_start_m);
  EXPECT_NEAR(m.decel_length_m,
              (v_meet * v_meet - m.buffer_speed_mps * m.buffer_speed_mps) / (2 * o.decel_mps2),
              1e-3);
  // Continuity: the ramp meets vbar at the start of the deceleration area.
  EXPECT_NEAR(RampSpeed(m.buffer_speed_mps, o.decel_mps2, m.buffer_start_m, m.decel_start_m),
              v_meet, 1e-4);

  bool saw_ramp = false, saw_buffer = false;
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    EXPECT_LE(d.target_speed_mps[i], s.smooth[i]) << s.x[i];
    const double xi = s.x[i];
    if (xi >= m.buffer_start_m && xi <= m.x_bn_m) {
      saw_buffer = true;
      EXPECT_EQ(d.max_headway[i], 2);
      // min(u_b, vbar), lowered only where vbar drops into the queue faster than a_d.
      EXPECT_LE(d.target_speed_mps[i], std::min(m.buffer_speed_mps, s.smooth[i]));
    } else if (xi >= m.decel_start_m && xi < m.buffer_start_m) {
      saw_ramp = true;
      EXPECT_EQ(d.max_headway[i], 1);
      // On the ramp the target is the ramp itself (it is below vbar there).
      EXPECT_NEAR(d.target_speed_mps[i],
                  RampSpeed(m.buffer_speed_mps, o.decel_mps2, m.buffer_start_m, xi), 1e-9);
    } else {
      EXPECT_EQ(d.max_headway[i], 0);
      EXPECT_DOUBLE_EQ(d.target_speed_mps[i], s.smooth[i]);
    }
  }
  EXPECT_TRUE(saw_ramp);
  EXPECT_TRUE(saw_buffer);
  // Kinematic deceleration along the ramp and into the buffer never exceeds a_d:
  // (u(x)^2 - u(x+dx)^2) / (2 dx) <= a_d, from the last point upstream of the ramp
  // (continuity with vbar) to the first buffer point.
  for (std::size_t i = 0; i + 1 < s.x.size(); ++i) {
    if (s.x[i + 1] < m.decel_start_m - 10.0 || s.x[i] > m.buffer_start_m) continue;
    const double u0 = d.target_speed_mps[i], u1 = d.target_speed_mps[i + 1];
    EXPECT_LE((u0 * u0 - u1 * u1) / (2 * (s.x[i + 1] - s.x[i])), o.decel_mps2 + 0.05) << s.x[i];
  }
}

TEST(DesignTargetSpeed, RampMeetsAConstantUpstreamSpeedAtTheKinematicLength) {
  // vbar = 30 upstream of the buffer: l_d = (30^2 - u_b^2) / (2 a_d) exactly.
  const DesignOptions o = Options();
  const auto x = Grid(5.0, 4000.0);
  std::vector<double> rho, v;
  for (double p : x) {
    rho.push_back(p >= 3000 && p <= 3500 ? 0.3 : 0.0);
    v.push_back(p >= 3000 && p <= 3500 ? 7.5 : 30.0);
  }
  const TargetDesign d = DesignTargetSpeed(o, x, v, rho, 3500.0, 0.1);
  ASSERT_EQ(d.summary.status, DesignStatus::kConverged);
  const double ub = 22.5;
  EXPECT_DOUBLE_EQ(d.summary.buffer_speed_mps, ub);
  EXPECT_NEAR(d.summary.buffer_length_m, 0.3 * 502.5 / 0.1, 1e-4);  // ramp 2997.5..3000
  EXPECT_EQ(d.summary.decel_status, DecelStatus::kConverged);
  EXPECT_NEAR(d.summary.decel_length_m, (900.0 - ub * ub) / (2 * 0.5), 1e-3);
}

TEST(DesignTargetSpeed, NoBottleneckOrNoBufferGivesTheSmoothedProfile) {
  const DesignOptions o = Options();
  const Scenario s = MakeScenario(o);
  auto expect_smoothed = [&](const TargetDesign& d, DesignStatus st) {
    EXPECT_EQ(d.summary.status, st) << DesignStatusName(d.summary.status);
    EXPECT_FALSE(d.summary.has_buffer());
    EXPECT_EQ(d.target_speed_mps, s.smooth);
    EXPECT_EQ(d.max_headway, std::vector<int>(s.x.size(), 0));
  };
  expect_smoothed(DesignTargetSpeed(o, s.x, s.smooth, s.rho, std::nullopt, 0.1),
                  DesignStatus::kNoBottleneck);
  expect_smoothed(DesignTargetSpeed(o, s.x, s.smooth, s.rho, 5000.0, 0.1),
                  DesignStatus::kOutsideGrid);
  expect_smoothed(DesignTargetSpeed(o, s.x, s.smooth, s.rho, 1000.0, 0.1),
                  DesignStatus::kNoQueue);  // no queue at 1000
  expect_smoothed(DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, 0.35),
                  DesignStatus::kRhoBAboveQueue);
}

TEST(DesignTargetSpeed, ClampedBufferAndFlooredSpeed) {
  DesignOptions o = Options();
  o.max_buffer_length_m = 800.0;
  const Scenario s = MakeScenario(o);
  // rho_b = 0.39: u_b = 0.75 m/s is floored to min_target_speed_mps. rho_b = 0.04 < 0.05
  // everywhere upstream: no root, clamped to 800 m.
  TargetDesign d = DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, 0.39);
  EXPECT_EQ(d.summary.status, DesignStatus::kRhoBAboveQueue);  // 0.39 > 0.3
  d = DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, 0.04);
  EXPECT_EQ(d.summary.status, DesignStatus::kClampedToMax);
  EXPECT_DOUBLE_EQ(d.summary.buffer_length_m, 800.0);
  for (std::size_t i = 0; i < s.x.size(); ++i) EXPECT_LE(d.target_speed_mps[i], s.smooth[i]);

  // Queue denser than rho_max-ish: floor of u_b.
  const auto x = Grid(10.0, 3000.0);
  std::vector<double> rho, v;
  for (double p : x) {
    rho.push_back(p >= 2000 && p <= 2500 ? 0.395 : 0.0);
    v.push_back(p >= 2000 && p <= 2500 ? 0.3 : 30.0);
  }
  d = DesignTargetSpeed(o, x, v, rho, 2500.0, 0.39);
  ASSERT_TRUE(d.summary.has_buffer());
  EXPECT_DOUBLE_EQ(d.summary.buffer_speed_mps, o.min_target_speed_mps);
  for (std::size_t i = 0; i < x.size(); ++i) EXPECT_LE(d.target_speed_mps[i], v[i]);
}

TEST(DesignTargetSpeed, RampReachingTheGridStartHasNoJump) {
  DesignOptions o = Options();
  o.decel_mps2 = 0.01;  // very gentle: the ramp cannot reach vbar on the road
  const auto x = Grid(10.0, 3000.0);
  std::vector<double> rho, v;
  for (double p : x) {
    rho.push_back(p >= 2500 ? 0.3 : 0.0);
    v.push_back(p >= 2500 ? 7.5 : 30.0);
  }
  const TargetDesign d = DesignTargetSpeed(o, x, v, rho, 3000.0, 0.2);
  ASSERT_EQ(d.summary.status, DesignStatus::kConverged);
  EXPECT_EQ(d.summary.decel_status, DecelStatus::kReachesGridStart);
  EXPECT_NEAR(d.summary.decel_start_m, 0.0, 1e-9);
  // Upstream of the buffer the target is the ramp everywhere (no jump back to vbar).
  for (std::size_t i = 0; i + 1 < x.size() && x[i] < d.summary.buffer_start_m; ++i) {
    const double u0 = d.target_speed_mps[i], u1 = d.target_speed_mps[i + 1];
    EXPECT_EQ(d.max_headway[i], 1);
    EXPECT_LE((u0 * u0 - u1 * u1) / (2 * 10.0), o.decel_mps2 + 1e-9) << x[i];
    EXPECT_LT(u0, v[i]);
  }
  for (std::size_t i = 0; i < x.size(); ++i) EXPECT_LE(d.target_speed_mps[i], v[i]);
}

TEST(DesignTargetSpeed, AllocationFreeFormMatches) {
  const DesignOptions o = Options();
  const Scenario s = MakeScenario(o);
  const TargetDesign d = DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, 0.15);
  std::vector<double> t(s.x.size(), -1.0);
  std::vector<int> g(s.x.size(), -1);
  const DesignSummary m = DesignTargetSpeed(o, s.x.data(), s.smooth.data(), s.rho.data(),
                                            s.x.size(), s.x_bn, 0.15, t.data(), g.data());
  EXPECT_EQ(t, d.target_speed_mps);
  EXPECT_EQ(g, d.max_headway);
  EXPECT_DOUBLE_EQ(m.buffer_length_m, d.summary.buffer_length_m);
  EXPECT_DOUBLE_EQ(m.decel_length_m, d.summary.decel_length_m);
}

TEST(DesignTargetSpeed, RejectsBadInput) {
  const DesignOptions o = Options();
  const Scenario s = MakeScenario(o);
  std::vector<double> short_rho(s.rho.begin(), s.rho.end() - 1);
  EXPECT_THROW(DesignTargetSpeed(o, s.x, s.smooth, short_rho, s.x_bn, 0.1), InputError);
  EXPECT_THROW(DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, -0.1), InputError);
  EXPECT_THROW(DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, std::nan("")), InputError);
  EXPECT_THROW(DesignTargetSpeed(o, s.x, s.smooth, s.rho, std::nan(""), 0.1), InputError);
  std::vector<double> bad_x = s.x;
  std::swap(bad_x[3], bad_x[4]);
  EXPECT_THROW(DesignTargetSpeed(o, bad_x, s.smooth, s.rho, s.x_bn, 0.1), InputError);
  std::vector<double> bad_rho = s.rho;
  bad_rho[7] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(DesignTargetSpeed(o, s.x, s.smooth, bad_rho, s.x_bn, 0.1), InputError);
  EXPECT_THROW(DesignTargetSpeed(o, {}, {}, {}, std::nullopt, 0.1), InputError);
}

// Issue 26: rho_b = 0 is "off", the paper pipeline's else-branch: the smoothed profile and
// the open road's gap exactly, where any rho_b > 0 lays a buffer.
TEST(DesignTargetSpeed, OffGivesTheSmoothedProfileExactly) {
  const DesignOptions o = Options();
  const Scenario s = MakeScenario(o);
  ASSERT_TRUE(DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, 0.15).summary.has_buffer());
  const TargetDesign d = DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, 0.0);
  EXPECT_EQ(d.summary.status, DesignStatus::kOff);
  EXPECT_STREQ(DesignStatusName(d.summary.status), "off");
  EXPECT_FALSE(d.summary.has_buffer());
  EXPECT_EQ(d.summary.x_bn_m, s.x_bn);
  EXPECT_EQ(d.target_speed_mps, s.smooth);  // bit for bit
  EXPECT_EQ(d.max_headway, std::vector<int>(s.x.size(), o.gap_elsewhere));
}

TEST(PreventiveDesign, OffGivesTheSmoothedProfileWhereAnyBufferMeters) {
  DesignOptions o = Options();
  o.mode = BufferMode::kPreventive;
  o.metered_capacity_veh_per_s = 1.0;
  o.law.alpha = 0.75;
  o.Validate();
  const Scenario s = MakeScenario(o);
  for (double rho_b : {0.05, 0.2, 0.35})
    EXPECT_TRUE(DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, rho_b).summary.has_buffer());
  const TargetDesign d = DesignTargetSpeed(o, s.x, s.smooth, s.rho, s.x_bn, 0.0);
  EXPECT_EQ(d.summary.status, DesignStatus::kOff);
  EXPECT_EQ(d.target_speed_mps, s.smooth);
  EXPECT_EQ(d.summary.excess_veh, 0.0);  // nothing measured: no meter
}

TEST(SiteControllability, TakesTheDesignsParameters) {
  DesignOptions o = Options();
  o.metered_capacity_veh_per_s = 1.5;
  o.release_margin = 0.07;
  o.law.alpha = 0.6;
  const ControllabilityInput in = SiteControllability(o, 1.4);
  EXPECT_EQ(in.road.gamma_mps, o.fd.gamma_mps);
  EXPECT_EQ(in.road.rho_max_veh_per_m, o.fd.rho_max_veh_per_m);
  EXPECT_EQ(in.law.alpha, 0.6);
  EXPECT_EQ(in.metered_capacity_veh_per_s, 1.5);
  EXPECT_EQ(in.dropped_discharge_veh_per_s, 1.4);
  EXPECT_EQ(in.min_speed_mps, o.min_target_speed_mps);
  EXPECT_EQ(in.margin, 0.07);
  EXPECT_EQ(in.through_share, 1.0);
  EXPECT_FALSE(in.platoon_locks);
}

TEST(DesignOptions, ValidateNamesTheOffendingKey) {
  auto expect_key = [](DesignOptions o, const std::string& key) {
    try {
      o.Validate("env.buffer");
      ADD_FAILURE() << "no throw for " << key;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("env.buffer." + key), std::string::npos) << e.what();
    }
  };
  DesignOptions o;
  EXPECT_NO_THROW(o.Validate());
  o = DesignOptions{};
  o.queue_density_veh_per_m = 0.0;
  expect_key(o, "queue_density_veh_per_m");
  o = DesignOptions{};
  o.queue_density_veh_per_m = 0.5;
  expect_key(o, "queue_density_veh_per_m");
  o = DesignOptions{};
  o.decel_mps2 = -0.1;
  expect_key(o, "decel_mps2");
  o = DesignOptions{};
  o.max_buffer_length_m = 0.0;
  expect_key(o, "max_buffer_length_m");
  o = DesignOptions{};
  o.min_target_speed_mps = 31.0;
  expect_key(o, "min_target_speed_mps");
  o = DesignOptions{};
  o.solver_tolerance_m = 0.0;
  expect_key(o, "solver_tolerance_m");
  o = DesignOptions{};
  o.gap_in_buffer = 3;
  expect_key(o, "gap_in_buffer");
  o = DesignOptions{};
  o.gap_in_deceleration = -1;
  expect_key(o, "gap_in_deceleration");
  o = DesignOptions{};
  o.gap_elsewhere = 5;
  expect_key(o, "gap_elsewhere");
  o = DesignOptions{};
  o.fd.gamma_mps = 0.0;
  // The density estimate's FD is its own table, [fd], whatever the design's prefix.
  try {
    o.Validate("env.buffer");
    ADD_FAILURE() << "no throw for fd.gamma_mps";
  } catch (const KeyError& e) {
    EXPECT_EQ(e.key(), "fd.gamma_mps");
  }
}

TEST(DesignTargetSpeed, DecelerationBoundedEverywhereUpstreamOfTheBottleneck) {
  // A queue whose smoothed speed drops from 26 to 4 m/s within 100 m: min(u_b, vbar) alone
  // would decelerate far harder than a_d inside the buffer; the backward sweep caps it.
  const DesignOptions o = Options();
  const auto x = Grid(10.0, 4000.0);
  const auto rho = Density(x, [](double p) { return p > 2500 ? 0.05 : p >= 1800 ? 0.35 : 0.05; });
  std::vector<double> vbar;
  for (double r : rho) vbar.push_back(o.fd.Speed(r));  // unsmoothed: a sharp drop
  const TargetDesign d = DesignTargetSpeed(o, x, vbar, rho, 2505.0, 0.15);
  ASSERT_TRUE(d.summary.has_buffer());
  double steepest_vbar = 0.0;
  for (std::size_t i = 0; i + 1 < x.size() && x[i + 1] <= d.summary.x_bn_m; ++i) {
    const double u0 = d.target_speed_mps[i], u1 = d.target_speed_mps[i + 1];
    EXPECT_LE((u0 * u0 - u1 * u1) / (2.0 * (x[i + 1] - x[i])), o.decel_mps2 + 1e-9) << x[i];
    EXPECT_LE(u0, vbar[i]) << x[i];
    steepest_vbar = std::max(
        steepest_vbar, (vbar[i] * vbar[i] - vbar[i + 1] * vbar[i + 1]) / (2.0 * (x[i + 1] - x[i])));
  }
  EXPECT_GT(steepest_vbar, 10.0 * o.decel_mps2);  // the case really needs the cap
  // Downstream of x_bn the target is the smoothed profile, untouched.
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i] <= d.summary.x_bn_m) continue;
    EXPECT_EQ(d.target_speed_mps[i], vbar[i]) << x[i];
  }
}

// ---------------------------------------------------------------------------------------
// Preventive mode (header, P1-P6) on synthetic profiles of the default 4-lane road.

DesignOptions Preventive() {
  DesignOptions o;
  o.mode = BufferMode::kPreventive;
  o.fd = GreenshieldsFd{30.0, 0.32};
  o.decel_mps2 = 0.5;
  o.max_buffer_length_m = 8000.0;
  o.min_target_speed_mps = 2.0;
  o.solver_tolerance_m = 1e-6;
  o.metered_capacity_veh_per_s = 1.633;
  o.law.alpha = 0.75;
  o.release_margin = 0.05;
  o.min_excess_veh = 5.0;
  o.hold_time_s = 300.0;
  o.lookahead_m = 8000.0;
  o.Validate();
  return o;
}

struct PreventiveCase {
  std::vector<double> x, vbar, rho, target;
  std::vector<int> gap;
  DesignSummary Run(const DesignOptions& o, double rho_b, double x_bn = 8600.0) {
    target.resize(x.size());
    gap.resize(x.size());
    return DesignTargetSpeed(o, x.data(), vbar.data(), rho.data(), x.size(), x_bn, rho_b,
                             target.data(), gap.data());
  }
};

// Free flow just below the metered density, plus `block` veh/m on [a, b].
PreventiveCase Surge(double a, double b, double block) {
  const DesignOptions o = Preventive();
  const double rho_m = FreeDensityAtFlow(o.fd, 0.95 * 1.633);
  PreventiveCase c;
  c.x = Grid(1.0, 10000.0);
  c.rho = Density(c.x, [&](double p) { return p >= a && p <= b ? block : rho_m - 0.02; });
  c.vbar.assign(c.x.size(), 25.0);
  return c;
}

TEST(PreventiveDesign, LightTrafficIsNeverSlowed) {
  PreventiveCase c = Surge(0.0, -1.0, 0.0);  // no block: everywhere below rho_m
  const DesignSummary s = c.Run(Preventive(), 0.25);
  EXPECT_EQ(s.status, DesignStatus::kNoExcess);
  EXPECT_NEAR(s.excess_veh, 0.0, 1e-12);
  EXPECT_EQ(c.target, c.vbar);
  for (int g : c.gap) EXPECT_EQ(g, 0);
}

TEST(PreventiveDesign, ExcessStretchAndSpeedFollowTheEquations) {
  const DesignOptions base = Preventive();
  const double q_t = 0.95 * 1.633;
  const double rho_m = FreeDensityAtFlow(base.fd, q_t);
  // A surge of free flow above the metered rate (f(0.12) = 2.25 veh/s) on [3000, 4000].
  PreventiveCase c = Surge(3000.0, 4000.0, 0.12);
  // The block plus the positive parts of its two 1 m ramps (triangles) from rho_m - 0.02.
  const double excess = (0.12 - rho_m) * 1000.0 + (0.12 - rho_m) * (0.12 - rho_m) / (0.14 - rho_m);
  // rho_b = 0.2: u_b = V(0.2) = 11.25 m/s, faster than the release speed. A short holding
  // time first, so the storage condition binds.
  DesignOptions o = base;
  o.hold_time_s = 20.0;
  DesignSummary s = c.Run(o, 0.2);
  ASSERT_TRUE(s.has_buffer()) << DesignStatusName(s.status);
  EXPECT_NEAR(s.excess_veh, excess, 1e-6);
  EXPECT_NEAR(s.meter_target_veh_per_s, q_t, 1e-12);
  EXPECT_NEAR(s.buffer_speed_mps, 11.25, 1e-12);
  EXPECT_NEAR(s.meter_flow_veh_per_s, MeterFlow(o.fd, 0.75, 11.25), 1e-12);
  const double storage = excess / (0.2 - rho_m);
  EXPECT_GT(storage, 11.25 * o.hold_time_s);  // the storage condition binds here
  EXPECT_NEAR(s.buffer_length_m, storage, 1e-6);
  EXPECT_EQ(s.status, DesignStatus::kConverged);
  EXPECT_NEAR(s.buffer_start_m, 8600.0 - storage, 1e-6);
  // Target: u_b on the stretch, the ramp upstream, vbar downstream; gaps 2/1/0.
  for (size_t i = 0; i < c.x.size(); ++i) {
    const double xi = c.x[i];
    EXPECT_LE(c.target[i], c.vbar[i] + 1e-12);
    if (xi >= s.buffer_start_m && xi <= 8600.0) {
      EXPECT_NEAR(c.target[i], 11.25, 1e-9) << xi;
      EXPECT_EQ(c.gap[i], 2);
    } else if (xi > 8600.0) {
      EXPECT_EQ(c.target[i], 25.0);
    }
  }
  EXPECT_NEAR(s.decel_length_m, (25.0 * 25.0 - 11.25 * 11.25) / (2.0 * 0.5), 1e-3);

  // A longer holding time makes the holding condition bind: l_b = u_b * hold.
  DesignOptions hold = o;
  hold.hold_time_s = 600.0;
  s = c.Run(hold, 0.2);
  EXPECT_NEAR(s.buffer_length_m, 11.25 * 600.0, 1e-9);
  // ... and the limit clamps it.
  hold.hold_time_s = 3600.0;
  s = c.Run(hold, 0.2);
  EXPECT_EQ(s.status, DesignStatus::kClampedToMax);
  EXPECT_NEAR(s.buffer_length_m, 8000.0, 1e-9);
}

TEST(PreventiveDesign, ReleaseRateNeverExceedsTheMargin) {
  const DesignOptions o = Preventive();
  const double q_t = 0.95 * 1.633;
  const double w_release = *MeterSpeed(o.fd, 0.75, q_t);
  PreventiveCase c = Surge(3000.0, 4000.0, 0.12);
  for (double rho_b = 0.01; rho_b < 0.32; rho_b += 0.01) {
    const DesignSummary s = c.Run(o, rho_b);
    ASSERT_TRUE(s.has_buffer()) << rho_b;
    EXPECT_LE(s.meter_flow_veh_per_s, q_t * (1.0 + 1e-12)) << rho_b;
    EXPECT_GE(s.buffer_speed_mps, w_release - 1e-12) << rho_b;
    if (o.fd.Speed(rho_b) < w_release) {
      // A slower request is floored at the release speed: the meter sits at q_t exactly.
      EXPECT_NEAR(s.buffer_speed_mps, w_release, 1e-12);
      EXPECT_NEAR(s.meter_flow_veh_per_s, q_t, 1e-9);
    } else {
      EXPECT_NEAR(s.buffer_speed_mps, o.fd.Speed(rho_b), 1e-12);
    }
  }
}

TEST(PreventiveDesign, StaysOnWhileStoredVehiclesRemain) {
  // No surge arriving, but a stored queue (0.2 veh/m, congested) just upstream of x_bn.
  PreventiveCase c = Surge(7600.0, 8600.0, 0.2);
  const DesignOptions o = Preventive();
  const DesignSummary s = c.Run(o, 0.27);
  ASSERT_TRUE(s.has_buffer());
  const double rho_m = FreeDensityAtFlow(o.fd, 0.95 * 1.633);
  EXPECT_NEAR(s.excess_veh,
              (0.2 - rho_m) * 1000.0 + 0.5 * (0.2 - rho_m) * (0.2 - rho_m) / (0.22 - rho_m), 1e-6);
  // A small remainder below min_excess_veh switches it off.
  PreventiveCase small = Surge(8500.0, 8520.0, 0.2);
  EXPECT_EQ(small.Run(o, 0.27).status, DesignStatus::kNoExcess);
  // The paper's mode on the same stored queue: rho_b = 0.27 is above the queue's 0.2, so
  // it lays no buffer (its u_b would be slower than the queue), the preventive one does.
  DesignOptions paper = o;
  paper.mode = BufferMode::kPaper;
  paper.queue_density_veh_per_m = 0.12;
  EXPECT_EQ(c.Run(paper, 0.27).status, DesignStatus::kRhoBAboveQueue);
}

TEST(PreventiveDesign, ValidateNamesThePreventiveKeys) {
  auto expect_key = [](DesignOptions o, const std::string& key) {
    try {
      o.Validate("buffer");
      ADD_FAILURE() << "no throw for " << key;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("buffer." + key), std::string::npos) << e.what();
    }
  };
  DesignOptions o = Preventive();
  o.metered_capacity_veh_per_s = 0.0;
  expect_key(o, "metered_capacity_veh_per_s");
  o = Preventive();
  o.law.alpha = 1.0;
  expect_key(o, "alpha");
  o = Preventive();
  o.release_margin = 1.0;
  expect_key(o, "release_margin");
  o = Preventive();
  o.min_excess_veh = -1.0;
  expect_key(o, "min_excess_veh");
  o = Preventive();
  o.hold_time_s = std::numeric_limits<double>::quiet_NaN();
  expect_key(o, "hold_time_s");
  o = Preventive();
  o.lookahead_m = 0.0;
  expect_key(o, "lookahead_m");
  // Paper mode does not need the preventive keys.
  o = Preventive();
  o.mode = BufferMode::kPaper;
  o.metered_capacity_veh_per_s = 0.0;
  EXPECT_NO_THROW(o.Validate());
}

// ---------------------------------------------------------------------------------------
// Issue 16: the one-lane car-following law in P4, and release_before_m.

TEST(PreventiveDesign, CarFollowingLawCapsTheBufferSpeedAtTheReleaseSpeed) {
  DesignOptions o = Preventive();
  o.law.car_following = true;
  o.law.jam_spacing_m = 7.0 / 4.0;  // four lanes of platoons at s = 7 m, T = 1.2 s, side by side
  o.law.time_headway_s = 1.2 / 4.0;
  o.Validate();
  const double q_t = 0.95 * 1.633;
  // The speed whose platoons flow at q_t: w = q_t s / (1 - q_t T).
  const double w_rel = q_t * o.law.jam_spacing_m / (1.0 - q_t * o.law.time_headway_s);
  ASSERT_GT(w_rel, 2.0);
  PreventiveCase c = Surge(3000.0, 4000.0, 0.12);
  // A low rho_b (V(rho_b) fast) is capped at the release speed: the meter passes q_t.
  const DesignSummary fast = c.Run(o, 0.05);
  ASSERT_TRUE(fast.has_buffer());
  EXPECT_NEAR(fast.buffer_speed_mps, w_rel, 1e-9);
  EXPECT_NEAR(fast.meter_flow_veh_per_s, std::min(q_t, MeterFlow(o.fd, o.law, w_rel)), 1e-12);
  EXPECT_LE(fast.meter_flow_veh_per_s, q_t + 1e-12);
  // A high rho_b (slower than the release) is kept: it meters less.
  const double rho_slow = o.fd.Density(0.5 * w_rel);
  const DesignSummary slow = c.Run(o, rho_slow);
  EXPECT_NEAR(slow.buffer_speed_mps, 0.5 * w_rel, 1e-9);
  EXPECT_LT(slow.meter_flow_veh_per_s, fast.meter_flow_veh_per_s);
  // The alpha law on the same input goes the other way (u_b >= its release speed).
  const DesignSummary alpha = c.Run(Preventive(), rho_slow);
  EXPECT_GE(alpha.buffer_speed_mps, 0.5 * w_rel);
  // Bad law parameters are named.
  o.law.jam_spacing_m = -1.0;
  try {
    o.Validate("buffer");
    ADD_FAILURE() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("buffer.jam_spacing_m"), std::string::npos) << e.what();
  }
}

TEST(PreventiveDesign, ReleaseBeforeEndsTheStretchUpstreamOfTheHead) {
  DesignOptions o = Preventive();
  PreventiveCase c = Surge(3000.0, 4000.0, 0.12);
  const DesignSummary at = c.Run(o, 0.2);
  const std::vector<double> t_at = c.target;
  o.release_before_m = 100.0;
  o.Validate();
  const DesignSummary before = c.Run(o, 0.2);
  ASSERT_TRUE(before.has_buffer());
  EXPECT_EQ(before.buffer_speed_mps, at.buffer_speed_mps);
  EXPECT_EQ(before.excess_veh, at.excess_veh);  // measured at x_bn all the same
  EXPECT_NEAR(before.buffer_start_m + before.buffer_length_m, 8600.0 - 100.0, 1e-9);
  for (std::size_t i = 0; i < c.x.size(); ++i) {
    if (c.x[i] > 8500.0) {
      EXPECT_EQ(c.target[i], c.vbar[i]) << c.x[i];  // the last 100 m: vbar
    } else if (c.x[i] >= before.buffer_start_m) {
      EXPECT_EQ(c.target[i], std::min(before.buffer_speed_mps, c.vbar[i])) << c.x[i];
    }
  }
  EXPECT_LT(t_at[8600], c.vbar[8600]);  // without it the head itself is in the buffer
  o.release_before_m = -1.0;
  EXPECT_THROW(o.Validate(), InputError);
  o.release_before_m = 0.0;
  o.switch_on_s = std::nan("");
  try {
    o.Validate("buffer");
    ADD_FAILURE() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("buffer.switch_on_s"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace vsl::design
