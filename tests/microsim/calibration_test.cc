// Calibration from Edie cells (src/microsim/calibration.h) on synthetic data with known
// answers: a Greenshields road sampled through EdieGrid, a zone series, AV-frame cells.
#include "src/microsim/calibration.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "src/microsim/edie.h"
#include "src/model/dynamic_zone.h"

namespace vsl::microsim {
namespace {

using ::testing::HasSubstr;

constexpr double kGamma = 30.0, kRhoMax = 0.08;
double V(double rho) { return kGamma * (1.0 - rho / kRhoMax); }

MicrosimOptions Corridor() {
  MicrosimOptions o;
  o.length_m = 11000.0;
  o.zone.start_m = 9000.0;
  o.zone.end_m = 9600.0;
  return o;
}

// An AV-frame cell of probe AV `av` at bin centre t, cell centre xi, AV at x and speed w.
AvFrameCell ProbeCell(int av, double t, double xi, double x, double w) {
  AvFrameCell c;
  c.av = av;
  c.t_s = t;
  c.xi_m = xi;
  c.av_x_m = x;
  c.av_speed_mps = w;
  c.av_time_s = 60.0;
  c.target_mps = w;
  return c;
}

CellGrid FromEdie(const EdieGrid& g) {
  CellGrid c;
  c.x_m = g.XCentres();
  c.t_s = g.TCentres();
  c.density_veh_per_m = g.Density();
  c.flow_veh_per_s = g.Flow();
  c.speed_mps = g.Speed();
  return c;
}

TEST(CalibrationTest, RecoversAKnownFdFromSyntheticEdieCells) {
  // Vehicles in uniform states: in minute j the whole road holds density rho_j, every vehicle
  // at V(rho_j), sampled every 0.5 s as Microsim samples SUMO (distance and time per step at
  // the step's midpoint) into 100 m x 60 s cells.
  const MicrosimOptions o = Corridor();
  const std::vector<double> rhos = {0.004, 0.008, 0.012, 0.016, 0.02, 0.03,
                                    0.04,  0.05,  0.06,  0.065, 0.07, 0.075};
  EdieGrid g(0.0, o.length_m, 100.0, 0.0, 60.0 * rhos.size(), 60.0);
  const double dt = 0.5;
  for (std::size_t j = 0; j < rhos.size(); ++j) {
    const double rho = rhos[j], v = V(rho), h = 1.0 / rho;
    const int n = static_cast<int>(o.length_m / h) + 2;
    for (int k = 0; k < n; ++k) {
      double x = k * h;
      for (double t = 60.0 * j; t < 60.0 * (j + 1) - 1e-9; t += dt) {
        const double mid = std::fmod(x + 0.5 * v * dt, o.length_m);  // a ring: always n on it
        g.Add(t + 0.5 * dt, mid, v * dt, dt, false);
        x += v * dt;
      }
    }
  }
  std::vector<double> k, q;
  CalibrationOptions co;
  SelectFdCells(FromEdie(g), o, co, &k, &q);
  // 12 minutes x the cells in [1000, 8800] and [9800, 11000] m.
  EXPECT_EQ(k.size(), rhos.size() * (78 + 12));
  const FdFit f = FitGreenshields(k, q);
  // Edie's cells see a vehicle count that is an integer per cell: the spacing rounds, and
  // cell densities scatter by +-1/(100 h) around rho. The fit still lands within 1%.
  EXPECT_NEAR(f.gamma_mps, kGamma, 0.01 * kGamma);
  EXPECT_NEAR(f.rho_max_veh_per_m, kRhoMax, 0.01 * kRhoMax);
  EXPECT_GT(f.r2, 0.99);
  // On exact points the fit is exact.
  std::vector<double> ek, eq;
  for (double r : rhos) {
    ek.push_back(r);
    eq.push_back(r * V(r));
  }
  const FdFit e = FitGreenshields(ek, eq);
  EXPECT_NEAR(e.gamma_mps, kGamma, 1e-9);
  EXPECT_NEAR(e.rho_max_veh_per_m, kRhoMax, 1e-12);
  EXPECT_NEAR(e.rmse_veh_per_s, 0.0, 1e-12);
  EXPECT_NEAR(e.capacity_veh_per_s(), kGamma * kRhoMax / 4.0, 1e-9);
}

TEST(CalibrationTest, FdFitRejectsDataWithoutAJamDensity) {
  EXPECT_THROW(FitGreenshields({0.01, 0.02}, {0.3, 0.6}), std::invalid_argument);
  // Free flow only (q = 30 rho exactly): no curvature, no rho_max.
  try {
    FitGreenshields({0.005, 0.01, 0.015, 0.02}, {0.15, 0.3, 0.45, 0.6});
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("no concave"));
  }
}

TEST(CalibrationTest, ZoneCapacityDropAndTheLawThatReproducesThem) {
  // 10 free minutes at 1440 veh/h (with one slower ramp-up minute), then 20 congested at
  // 1296 veh/h.
  std::vector<double> q, v;
  for (int i = 0; i < 10; ++i) {
    q.push_back(i == 0 ? 0.3 : 0.4);
    v.push_back(28.0);
  }
  for (int i = 0; i < 20; ++i) {
    q.push_back(0.36);
    v.push_back(6.0);
  }
  FdFit fd;
  fd.gamma_mps = kGamma;
  fd.rho_max_veh_per_m = kRhoMax;
  const ZoneFit z = FitZone(q, v, 30.0, fd, CalibrationOptions{});
  EXPECT_EQ(z.free_bins, 10u);
  EXPECT_EQ(z.congested_bins, 20u);
  EXPECT_NEAR(z.capacity_veh_per_s, 0.4, 1e-12);
  EXPECT_NEAR(z.dropped_discharge_veh_per_s, 0.36, 1e-12);
  // The PDE law (dynamic_zone.h) on that FD gives both back.
  model::DynamicZoneLaw law;
  law.onset_density_veh_per_m = z.onset_density_veh_per_m;
  law.full_density_veh_per_m = z.full_density_veh_per_m;
  law.congested_speed_limit_mps = z.congested_speed_limit_mps;
  const model::DynamicZoneCapacity c = model::ComputeDynamicZoneCapacity(law, kGamma, kRhoMax);
  EXPECT_NEAR(c.metered_capacity_veh_per_s, 0.4, 1e-6);
  EXPECT_NEAR(c.overloaded_discharge_veh_per_s, 0.36, 1e-9);
  EXPECT_NEAR(z.congested_speed_limit_mps, 4.0 * 0.36 / kRhoMax, 1e-9);
  // No 5 free bins in a row: no capacity.
  EXPECT_THROW(FitZone({0.4, 0.4, 0.36}, {28.0, 28.0, 6.0}, 30.0, fd, CalibrationOptions{}),
               std::invalid_argument);
}

TEST(CalibrationTest, OneLaneAvLawFromTheCellsBehindProbeAvs) {
  // Behind a probe AV at w, a car-following platoon at spacing h = 7 + 1.5 w (s0 + l = 7 m,
  // T = 1.5 s) drives at w: flow w / h, nothing passes (relative flow 0).
  const MicrosimOptions o = Corridor();
  std::vector<AvFrameCell> cells;
  int av = 0;
  for (double w : {2.0, 4.0, 6.0, 8.0}) {
    for (int bin = 0; bin < 3; ++bin) {
      for (double xi : {-150.0, -50.0, 50.0}) {
        AvFrameCell c = ProbeCell(av, 30.0 + 60.0 * bin, xi, 3000.0, w);
        c.density_veh_per_m = xi < 0 ? 1.0 / (7.0 + 1.5 * w) : 0.002;
        c.flow_veh_per_s = xi < 0 ? w * c.density_veh_per_m : 25.0 * 0.002;
        c.relative_flow_veh_per_s = c.flow_veh_per_s - w * c.density_veh_per_m;
        cells.push_back(c);
      }
    }
    ++av;
  }
  // Left out: a platoon still catching up (faster than the AV), a platoon shorter than the
  // cell (the cell upstream empty), a frame in the zone, a non-probe AV.
  auto pair = [&](double t, double density, double speed, double density2) {
    AvFrameCell a = cells[1];  // xi = -50
    a.t_s = t;
    a.density_veh_per_m = density;
    a.flow_veh_per_s = speed * density;
    AvFrameCell b = a;
    b.xi_m = -150.0;
    b.density_veh_per_m = density2;
    b.flow_veh_per_s = speed * density2;
    cells.insert(cells.end(), {a, b});
  };
  pair(1000.0, 0.05, 5.0, 0.05);  // catching up at 5 m/s behind an AV at 2
  pair(1100.0, 0.03, 2.0, 0.0);   // short platoon
  AvFrameCell zone = cells[1];
  zone.t_s = 1200.0;
  zone.av_x_m = 9300.0;
  AvFrameCell human = cells[1];
  human.t_s = 1300.0;
  human.target_mps = -1.0;
  cells.insert(cells.end(), {zone, human});
  std::vector<double> w, h;
  SelectAvLawCells(cells, o, CalibrationOptions{}, &w, &h);
  EXPECT_EQ(w.size(), 12u);
  const AvLawFit f = FitAvLaw(w, h);
  EXPECT_NEAR(f.jam_spacing_m, 7.0, 1e-9);
  EXPECT_NEAR(f.time_headway_s, 1.5, 1e-9);
  EXPECT_DOUBLE_EQ(f.min_speed_mps, 2.0);
  EXPECT_DOUBLE_EQ(f.max_speed_mps, 8.0);
  EXPECT_NEAR(f.FlowBehind(2.0) * 3600.0, 2.0 / 10.0 * 3600.0, 1e-6);
  EXPECT_THROW(FitAvLaw({4.0, 4.0, 4.0}, {13.0, 13.1, 12.9}), std::invalid_argument);
}

TEST(CalibrationTest, AlphaIsTheFlowPastTheAvOverF1) {
  // Four lanes: the flow past a probe AV at w is 0.6 F_1(w) ahead of it, with a queue
  // behind it; one bin without a queue behind (not active) does not count.
  MicrosimOptions o = Corridor();
  o.lanes = 4;
  FdFit fd;
  fd.gamma_mps = 30.0;
  fd.rho_max_veh_per_m = 0.32;
  std::vector<AvFrameCell> cells;
  int av = 0;
  for (double w : {5.0, 10.0}) {
    const double f1 = 0.32 * (30.0 - w) * (30.0 - w) / 120.0;
    for (int bin = 0; bin < 4; ++bin) {
      for (double xi : {-50.0, 50.0}) {
        AvFrameCell c = ProbeCell(av, 30.0 + 60.0 * bin, xi, 4000.0, w);
        const bool queue = bin < 3;
        c.density_veh_per_m = xi < 0 ? (queue ? 0.2 : 0.04) : 0.05;
        c.relative_flow_veh_per_s = xi < 0 ? 0.0 : (queue ? 0.6 * f1 : 0.1);
        c.flow_veh_per_s = c.relative_flow_veh_per_s + w * c.density_veh_per_m;
        cells.push_back(c);
      }
    }
    ++av;
  }
  const AlphaFit a = MeasureAlpha(cells, o, fd, CalibrationOptions{});
  ASSERT_EQ(a.probe_speed_mps.size(), 2u);
  EXPECT_EQ(a.total_bins, 6u);
  EXPECT_NEAR(a.alpha[0], 0.6, 1e-12);
  EXPECT_NEAR(a.alpha[1], 0.6, 1e-12);
  EXPECT_NEAR(a.alpha_mean, 0.6, 1e-12);
}

TEST(CalibrationTest, CountsStopAndGoCycles) {
  // Two locations: one with three stop-and-go cycles, one with a single standing queue.
  CellGrid m;
  m.x_m = {1025.0, 1075.0};
  for (int i = 0; i < 60; ++i) m.t_s.push_back(5.0 + 10.0 * i);
  for (int i = 0; i < 60; ++i) {
    const double wave = (i / 10) % 2 == 1 ? 2.0 : 25.0;  // low in 10-19, 30-39, 50-59
    const double queue = i >= 20 && i < 50 ? 3.0 : 28.0;
    m.speed_mps.push_back(wave);
    m.speed_mps.push_back(queue);
  }
  const WaveStats w = CountWaves(m, 1000.0, 2000.0, 30.0, CalibrationOptions{});
  EXPECT_EQ(w.locations, 2u);
  EXPECT_DOUBLE_EQ(w.max_cycles, 3.0);
  EXPECT_DOUBLE_EQ(w.cycles_per_location, 2.0);
}

TEST(CalibrationTest, FdAtAFixedJamDensityIsTheOneParameterLeastSquares) {
  // Cells exactly on q = 30 rho (1 - rho / 0.2): gamma 30 to round-off, RMSE 0, R^2 1.
  std::vector<double> k, q;
  for (double r : {0.01, 0.012, 0.015, 0.02}) {
    k.push_back(r);
    q.push_back(30.0 * r * (1.0 - r / 0.2));
  }
  const FdFit f = FitGreenshieldsAtJam(k, q, 0.2);
  EXPECT_NEAR(f.gamma_mps, 30.0, 1e-12);
  EXPECT_EQ(f.rho_max_veh_per_m, 0.2);
  EXPECT_EQ(f.cells, 4u);
  EXPECT_NEAR(f.rmse_veh_per_s, 0.0, 1e-15);
  // By hand, two cells off the curve: gamma = sum q g / sum g^2.
  const std::vector<double> k2 = {0.1, 0.05}, q2 = {1.0, 1.0};
  const double g1 = 0.1 * 0.5, g2 = 0.05 * 0.75;
  EXPECT_DOUBLE_EQ(FitGreenshieldsAtJam(k2, q2, 0.2).gamma_mps, (g1 + g2) / (g1 * g1 + g2 * g2));
  EXPECT_THROW(FitGreenshieldsAtJam({}, {}, 0.2), std::invalid_argument);
  EXPECT_THROW(FitGreenshieldsAtJam(k, q, 0.0), std::invalid_argument);
}

TEST(CalibrationTest, TheAuthorsLawTabulatedForThePde) {
  // The paper's zone (configs/microsim_paper.toml): c = 0.6, IDM v0 33, T 1, s0 2, l 4.
  ZoneLaw law;
  law.kind = ZoneLawKind::kIdmEquilibrium;
  law.coefficient = 0.6;
  law.idm = IdmEquilibrium{33.0, 1.0, 2.0, 4.0, 4.0};
  const double jam = law.idm.JamDensity();
  const ZoneTable t = TabulateAuthorsZoneLaw(law, jam, 33.0);
  ASSERT_EQ(t.density_veh_per_m.size(), 121u);
  EXPECT_EQ(t.capped_points, 0);
  EXPECT_EQ(t.density_veh_per_m.back(), jam);
  // At every point inside, the PDE's speed gamma_z (1 - rho / rho_max) is V_BN exactly (to
  // the rounding of one division and one product), so its flux is SUMO's static flux.
  for (std::size_t i = 0; i + 1 < t.density_veh_per_m.size(); ++i) {
    const double r = t.density_veh_per_m[i];
    EXPECT_NEAR(t.speed_mps[i] * (1.0 - r / jam), law.SpeedLimitAt(r), 1e-12) << i;
  }
  EXPECT_NEAR(t.speed_mps.front(), 0.6 * 33.0, 1e-12);
  EXPECT_NEAR(t.speed_mps.back(), 0.6 * 6.0, 1e-12);  // c (s0 + l) / T
  // The continuous limit: the last point inside is close to it.
  EXPECT_NEAR(t.speed_mps[119], t.speed_mps[120], 0.05);
  // The static peak (ZoneLaw::FluxPeak) and the interpolation's error against it.
  EXPECT_NEAR(t.peak_flux_veh_per_s, law.FluxPeak().flux_veh_per_s, 1e-6);
  EXPECT_LT(t.max_flux_error_veh_per_s, 0.002 * t.peak_flux_veh_per_s);
  EXPECT_GT(t.max_flux_error_veh_per_s, 0.0);
  // Through the PDE's own law function: the table points give the table speeds.
  model::DynamicZoneLaw pde;
  pde.table_density_veh_per_m = t.density_veh_per_m;
  pde.table_speed_mps = t.speed_mps;
  EXPECT_EQ(model::DynamicZoneSpeed(pde, 33.0, t.density_veh_per_m[40]), t.speed_mps[40]);
  // A low cap bites: the capped points are counted and the table stays below the cap.
  const ZoneTable capped = TabulateAuthorsZoneLaw(law, jam, 12.0);
  EXPECT_GT(capped.capped_points, 0);
  for (double v : capped.speed_mps) EXPECT_LE(v, 12.0);
  ZoneLaw linear = law;
  linear.kind = ZoneLawKind::kPiecewiseLinear;
  EXPECT_THROW(TabulateAuthorsZoneLaw(linear, jam, 33.0), std::invalid_argument);
}

}  // namespace
}  // namespace vsl::microsim
