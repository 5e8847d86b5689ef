// Every instruction-set path gives bit-identical results: the same simulation (inflow with
// a queue, a dynamic zone, a probe, AVs with a target-speed profile, in the same and in
// neighbouring cells, leaving the road) on each available path, compared bit for bit, and
// the benchmark's bare loop likewise. Cell counts that are not multiples of any vector
// width exercise the loops' remainders.
#include "src/model/step_kernels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "src/model/av_shock.h"
#include "src/model/flux.h"
#include "src/model/moving_bottleneck.h"
#include "src/model/time_stepper.h"

namespace vsl::model {
namespace {

uint64_t Bits(double x) {
  uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

void ExpectSameBits(const std::vector<double>& a, const std::vector<double>& b,
                    const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(Bits(a[i]), Bits(b[i])) << what << "[" << i << "]: " << a[i] << " vs " << b[i];
  }
}

void ExpectSameRoad(const RoadData& a, const RoadData& b, const std::string& path) {
  ExpectSameBits(a.rho, b.rho, path + " rho");
  ExpectSameBits(a.gamma, b.gamma, path + " gamma");
  ExpectSameBits(a.cum_probe_veh, b.cum_probe_veh, path + " cum_probe_veh");
  ASSERT_EQ(a.avs.size(), b.avs.size());
  for (size_t i = 0; i < a.avs.size(); ++i) {
    EXPECT_EQ(Bits(a.avs[i].position_m), Bits(b.avs[i].position_m)) << path << " av " << i;
    EXPECT_EQ(Bits(a.avs[i].speed_mps), Bits(b.avs[i].speed_mps)) << path << " av " << i;
    EXPECT_EQ(a.avs[i].on_road, b.avs[i].on_road) << path << " av " << i;
  }
  EXPECT_EQ(a.steps, b.steps) << path;
  EXPECT_EQ(Bits(a.t), Bits(b.t)) << path;
  for (auto [x, y, name] : {std::tuple{a.queue_veh, b.queue_veh, "queue"},
                            {a.cum_demand_veh, b.cum_demand_veh, "cum_demand"},
                            {a.cum_inflow_veh, b.cum_inflow_veh, "cum_inflow"},
                            {a.cum_outflow_veh, b.cum_outflow_veh, "cum_outflow"},
                            {a.total_travel_time_veh_s, b.total_travel_time_veh_s, "ttt"},
                            {a.total_distance_veh_m, b.total_distance_veh_m, "ttd"}}) {
    EXPECT_EQ(Bits(x), Bits(y)) << path << " " << name << ": " << x << " vs " << y;
  }
}

struct Scenario {
  RoadModel model;
  RoadData data;
};

// 3 km with an inflow above capacity of the zone (a queue forms), a dynamic zone, a probe,
// and AVs: two in one cell, one in the next, slow ones behind a target-speed profile, and
// one near the end that leaves during the run.
Scenario MakeScenario(int cells, bool tabulated = false) {
  RoadSpec spec;
  spec.length_m = 3000.0;
  spec.cells = cells;
  spec.upstream = UpstreamBoundary::kInflow;
  spec.inflow_veh_per_s = 3.5;  // above the capacity of 3 veh/s: a queue
  spec.downstream = DownstreamBoundary::kFree;
  ZoneSpec zone;
  zone.start_m = 2000.0;
  zone.end_m = 2400.0;
  zone.speed_limit_mps = 30.0;
  zone.dynamic = true;
  zone.law = {0.05, 0.25, 12.0, {}, {}};
  if (tabulated) {  // the authors' law as `vsl calibrate` tabulates it: falling, then flat
    zone.law.table_density_veh_per_m = {0.0, 0.04, 0.1, 0.2, 0.3};
    zone.law.table_speed_mps = {20.0, 17.5, 11.0, 6.0, 4.5};
  }
  ZoneSpec slow{600.0, 900.0, 24.0, false, {}};
  spec.zones = {slow, zone};
  spec.probes_m = {2400.0};
  const RoadModel m = BuildRoadModel(spec);
  std::vector<double> rho(m.cells);
  for (int j = 0; j < m.cells; ++j) {
    rho[j] = 0.04 + 0.3 * std::pow(std::sin(0.037 * j + 0.2), 2) * (j % 7 < 4 ? 1.0 : 0.4);
  }
  RoadData d = InitRoadData(m, rho);
  d.inflow_veh_per_s = spec.inflow_veh_per_s;
  d.target_speed.assign(m.cells, std::numeric_limits<double>::infinity());
  for (int j = m.cells / 3; j < m.cells / 2; ++j) d.target_speed[j] = 11.0;
  const double dx = m.dx;
  const double pos[] = {1100.0, 1100.0 + 0.3 * dx, 1100.0 + 1.2 * dx, 400.0, 1500.0, 2950.0};
  for (int k = 0; k < 6; ++k) {
    AvState av;
    av.position_m = pos[k];
    av.max_speed_mps = 9.0 + 2.0 * k;
    av.alpha = 0.5 + 0.05 * k;
    av.id = k;
    d.avs.push_back(av);
  }
  return {m, d};
}

class StepKernelsScenarioTest : public ::testing::TestWithParam<int> {};

TEST_P(StepKernelsScenarioTest, EveryPathGivesTheSameBits) {
  const Scenario s = MakeScenario(GetParam());
  const std::vector<Isa> paths = AvailableIsas();
  // Reference: the slowest path, stepped through the entry points one interval at a time
  // (as the environment does), counting the steps in which an AV reconstructs its cell.
  const SolverKernels& ref_k = KernelsFor(paths.front());
  RoadData ref = s.data;
  Workspace ref_ws;
  int reconstructing_steps = 0;
  for (int interval = 1; interval <= 20; ++interval) {
    const double t_end = 10.0 * interval;
    const double dt_max = ref_k.stable_dt(s.model, ref);
    while (ref.t < t_end) {
      const double remaining = t_end - ref.t;
      if (remaining <= dt_max * (1.0 + 1e-12)) {
        ref_k.step(s.model, ref, remaining, ref_ws);
        ref.t = t_end;
      } else {
        ref_k.step(s.model, ref, dt_max, ref_ws);
      }
      reconstructing_steps += ref_ws.reconstructed_cells > 0;
    }
  }
  // The scenario exercises what it claims: the AV pass, a queue, a leaving AV.
  EXPECT_GT(reconstructing_steps, 10);
  EXPECT_GT(ref.cum_demand_veh, ref.cum_inflow_veh);
  EXPECT_FALSE(ref.avs.back().on_road);
  EXPECT_TRUE(ref.avs.front().on_road);

  for (Isa isa : paths) {
    const SolverKernels& k = KernelsFor(isa);
    RoadData d = s.data;
    Workspace ws;
    for (int interval = 1; interval <= 20; ++interval)
      k.advance_to(s.model, d, 10.0 * interval, ws);
    ExpectSameRoad(ref, d, IsaName(isa));
  }
}

TEST_P(StepKernelsScenarioTest, TabulatedZoneGivesTheSameBitsOnEveryPath) {
  const Scenario s = MakeScenario(GetParam(), /*tabulated=*/true);
  const std::vector<Isa> paths = AvailableIsas();
  RoadData ref = s.data;
  Workspace ref_ws;
  for (int interval = 1; interval <= 20; ++interval)
    KernelsFor(paths.front()).advance_to(s.model, ref, 10.0 * interval, ref_ws);
  // The zone's cells hold the table's speed at the zone's mean density (set before the last
  // step, from the densities that step started from; recompute it from the law here).
  const RoadModel::DynamicZone& z = s.model.dynamic_zones.front();
  const double g = ref.gamma[z.first_cell];
  EXPECT_GE(g, 4.5);
  EXPECT_LE(g, 20.0);
  for (int j = z.first_cell; j < z.last_cell; ++j) EXPECT_EQ(Bits(ref.gamma[j]), Bits(g));
  for (Isa isa : paths) {
    RoadData d = s.data;
    Workspace ws;
    for (int interval = 1; interval <= 20; ++interval)
      KernelsFor(isa).advance_to(s.model, d, 10.0 * interval, ws);
    ExpectSameRoad(ref, d, IsaName(isa));
  }
}

TEST_P(StepKernelsScenarioTest, EntryPointsRunTheActivePath) {
  const Scenario s = MakeScenario(GetParam());
  const Isa saved = ActiveIsa();
  RoadData first;
  for (Isa isa : AvailableIsas()) {
    SetActiveIsa(isa, "test");
    RoadData d = s.data;
    Workspace ws;
    AdvanceTo(s.model, d, 120.0, ws);
    if (first.rho.empty()) {
      first = d;
    } else {
      ExpectSameRoad(first, d, IsaName(isa));
    }
  }
  SetActiveIsa(saved, "test");
}

// The shock states kept per AV (Workspace::av_shock) change no result: stepping with one
// workspace and with a fresh one every step gives the same bits, while the AVs cross cells
// of different target speeds and gamma (a speed-limit zone, a dynamic zone) and the AV
// order changes (AVs sorted against their index order).
TEST_P(StepKernelsScenarioTest, KeptShockStatesChangeNothing) {
  Scenario s = MakeScenario(GetParam());
  for (int j = 0; j < s.model.cells; ++j) {
    if (j % 9 < 4) s.data.target_speed[j] = 10.0 + 0.5 * (j % 9);
  }
  std::swap(s.data.avs[0], s.data.avs[4]);  // not in cell order: the sort runs
  for (Isa isa : AvailableIsas()) {
    const SolverKernels& k = KernelsFor(isa);
    RoadData kept = s.data, fresh = s.data;
    Workspace ws;
    int reconstructions = 0;
    while (kept.t < 200.0) {
      const double dt = k.stable_dt(s.model, kept);
      k.step(s.model, kept, dt, ws);
      Workspace scratch;
      k.step(s.model, fresh, dt, scratch);
      reconstructions += scratch.reconstructed_cells;
    }
    EXPECT_GT(reconstructions, 10);
    ExpectSameRoad(kept, fresh, IsaName(isa));
  }
}

// The AV pass (gather, vectorized reconstruction, per-cell selection) gives, on every
// path, the numbers of the scalar ReconstructAvCell per AV with the documented selection:
// per cell the lowest f(rho_hat), ties to the downstream-most AV; a face shared by two
// reconstructed cells takes the smaller flux; untouched faces keep their value.
void ExpectTheScalarReconstruction(const Scenario& s) {
  const RoadModel& m = s.model;
  const RoadData& d = s.data;
  const int n = m.cells;
  const double dt = 0.5 * m.dx / 30.0;
  const double up = 1.3, down = 2.9;
  const double inv = 1.0 / m.rho_max, rc = 0.5 * m.rho_max;
  auto demand = [&](int j) {  // the kernel's demand and supply (step_kernels.inc)
    const double a = std::min(d.rho[j], rc);
    return d.gamma[j] * a * (1.0 - a * inv);
  };
  auto supply = [&](int j) {
    const double b = std::max(d.rho[j], rc);
    return d.gamma[j] * b * (1.0 - b * inv);
  };
  // Reference.
  std::vector<double> face(n + 1);
  for (int j = 0; j <= n; ++j) face[j] = 100.0 + j;  // sentinels
  std::vector<double> speed(d.avs.size(), 0.0);
  struct Best {
    int av = -1;
    double f = 0.0, pos = 0.0, left = 0.0, right = 0.0, speed = 0.0;
  };
  std::vector<Best> best(n);
  int reconstructed = 0;
  for (size_t i = 0; i < d.avs.size(); ++i) {
    const AvState& av = d.avs[i];
    if (!av.on_road) continue;  // speed 0, no cell
    const int c = AvCell(m, av.position_m);
    const double v = AvMaxSpeed(d, av, c);
    const AvShock shock = MakeAvShock(d.gamma[c], m.rho_max, av.alpha, v);
    const CellReconstruction rec =
        ReconstructAvCell(shock, m.rho_max, Speed(d.gamma[c], m.rho_max, d.rho[c]),
                          d.rho[std::max(c - 1, 0)], d.rho[c], d.rho[std::min(c + 1, n - 1)],
                          c > 0 ? demand(c - 1) : up, c + 1 < n ? supply(c + 1) : down, m.dx, dt);
    speed[i] = std::min(v, Speed(d.gamma[c], m.rho_max, d.rho[c]));
    Best& b = best[c];
    if (rec.reconstructed &&
        (b.av < 0 || shock.flux_hat < b.f || (shock.flux_hat == b.f && av.position_m > b.pos)))
      b = {static_cast<int>(i), shock.flux_hat, av.position_m,
           rec.left_flux,       rec.right_flux, rec.av_speed};
  }
  int last_face = -1;
  for (int c = 0; c < n; ++c) {
    if (best[c].av < 0) continue;
    speed[best[c].av] = best[c].speed;
    face[c] = last_face == c ? std::min(face[c], best[c].left) : best[c].left;
    face[c + 1] = best[c].right;
    last_face = c + 1;
    ++reconstructed;
  }
  ASSERT_GT(reconstructed, 2);
  for (Isa isa : AvailableIsas()) {
    Workspace ws;
    ws.face_flux.resize(n + 1);
    for (int j = 0; j <= n; ++j) ws.face_flux[j] = 100.0 + j;
    KernelsFor(isa).apply_moving_bottlenecks(m, d, dt, up, down, ws);
    ExpectSameBits(ws.face_flux, face, std::string(IsaName(isa)) + " face flux");
    ExpectSameBits(ws.av_speed, speed, std::string(IsaName(isa)) + " AV speed");
    EXPECT_EQ(ws.reconstructed_cells, reconstructed) << IsaName(isa);
  }
}

TEST_P(StepKernelsScenarioTest, AvPassGivesTheScalarReconstruction) {
  Scenario s = MakeScenario(GetParam());
  // More AVs, some in the same cell, some out of index order (the sort runs).
  for (int k = 0; k < 12; ++k) {
    AvState av;
    av.position_m = 1000.0 + 37.0 * ((k * 7) % 12);
    av.max_speed_mps = 3.0 + 1.5 * (k % 5);
    av.alpha = 0.4 + 0.03 * k;
    av.id = 10 + k;
    s.data.avs.push_back(av);
  }
  ExpectTheScalarReconstruction(s);
}

// AVs in cell order (the env's case: pass 1 gathers once, no sort), in the first and the
// last cell, two in one cell, one off the road between them, two upstream of the road
// (AvCell clamps them into cell 0; the gather truncates instead of flooring); with and
// without a target profile; then 1 and 5 more in the last cell (row counts off every
// vector width).
TEST_P(StepKernelsScenarioTest, AvPassInCellOrderGivesTheScalarReconstruction) {
  Scenario s = MakeScenario(GetParam());
  const double dx = s.model.dx, len = s.model.length_m;
  const double pos[] = {-2.5 * dx, -0.3 * dx, 0.0,    0.4 * dx, 3.7 * dx,       3.9 * dx,  400.0,
                        1100.0,    1100.5,    1500.0, 2000.0,   2210.0,         2300.0,    2333.3,
                        2400.0,    2512.0,    2600.0, 2777.0,   len - 0.6 * dx, len - 1e-9};
  s.data.avs.clear();
  for (int k = 0; k < 20; ++k) {
    AvState av;
    av.position_m = pos[k];
    av.max_speed_mps = k == 5 ? -1.0 : 3.0 + 1.7 * (k % 6);  // a negative bound means stop
    av.alpha = 0.35 + 0.04 * k;
    av.on_road = k != 7;
    av.id = k;
    s.data.avs.push_back(av);
  }
  ExpectTheScalarReconstruction(s);
  s.data.target_speed.clear();
  ExpectTheScalarReconstruction(s);
  for (int extra : {1, 5}) {  // a scalar tail of 1 and of 5 rows
    Scenario t = s;
    for (int k = 0; k < extra; ++k) {
      AvState av = t.data.avs.back();
      av.position_m = t.model.length_m - 1e-10 * (k + 1);
      av.id = 100 + k;
      t.data.avs.push_back(av);
    }
    ExpectTheScalarReconstruction(t);
  }
}

// The rows kept from step to step inside AdvanceTo (AvRows, sorted again only when an AV
// passes another's cell) give the bits of steps that each load the AVs afresh: fast AVs
// behind slow ones pass them, two start in one cell in reverse index order, one leaves.
TEST_P(StepKernelsScenarioTest, RowsKeptAcrossStepsGiveTheFreshRowsBits) {
  Scenario s = MakeScenario(GetParam());
  s.data.target_speed.clear();
  s.data.avs.clear();
  const double pos[] = {1300.0, 1290.0, 500.0, 520.0, 2900.0, 100.0};
  const double vmax[] = {4.0, 25.0, 3.0, 28.0, 20.0, 27.0};
  for (int k = 0; k < 6; ++k) {
    AvState av;
    av.position_m = pos[k];
    av.max_speed_mps = vmax[k];
    av.alpha = 0.5;
    av.id = k;
    s.data.avs.push_back(av);
  }
  for (Isa isa : AvailableIsas()) {
    const SolverKernels& k = KernelsFor(isa);
    RoadData kept = s.data, fresh = s.data;
    Workspace ws;
    k.advance_to(s.model, kept, 240.0, ws);
    const double dt_max = k.stable_dt(s.model, fresh);
    while (fresh.t < 240.0) {
      const double remaining = 240.0 - fresh.t;
      Workspace scratch;
      if (remaining <= dt_max * (1.0 + 1e-12)) {
        k.step(s.model, fresh, remaining, scratch);
        fresh.t = 240.0;
      } else {
        k.step(s.model, fresh, dt_max, scratch);
      }
    }
    ExpectSameRoad(kept, fresh, IsaName(isa));
    // What the test claims: AVs passed one another, one left.
    EXPECT_GT(kept.avs[1].position_m, kept.avs[0].position_m) << IsaName(isa);
    EXPECT_GT(kept.avs[3].position_m, kept.avs[2].position_m) << IsaName(isa);
    EXPECT_FALSE(kept.avs[4].on_road) << IsaName(isa);
  }
}

// 400: the default road; 397 and 61: remainders of every vector width.
INSTANTIATE_TEST_SUITE_P(Cells, StepKernelsScenarioTest, ::testing::Values(400, 397, 61));

TEST(StepKernelsTest, BareLoopGivesTheSameBits) {
  // 3: fewer cells than one vector; 61, 397: remainders of every vector width.
  for (int n : {3, 61, 397, 512}) {
    std::vector<double> init(n);
    for (int j = 0; j < n; ++j) init[j] = 0.4 * std::pow(std::sin(0.05 * j * j), 2);
    std::vector<double> ref;
    for (Isa isa : AvailableIsas()) {
      std::vector<double> rho = init, dem(n), sup(n), flux(n + 1);
      for (int s = 0; s < 200; ++s) {
        KernelsFor(isa).bare_godunov_step(rho.data(), dem.data(), sup.data(), flux.data(), n, 30.0,
                                          0.4, 0.9 / 30.0);
      }
      if (ref.empty()) {
        ref = rho;
      } else {
        ExpectSameBits(ref, rho, std::string(IsaName(isa)) + " n=" + std::to_string(n));
      }
    }
    ASSERT_FALSE(ref.empty());
    for (double r : ref) {  // the state stays physical
      EXPECT_GE(r, 0.0);
      EXPECT_LE(r, 0.4);
    }
  }
}

// The update and the counters run in one pass (step_kernels.inc, FusedUpdateAndSums); it
// gives the bits of the three-pass form: the blocked sums of 32 partial sums over the
// densities before the update and over the interior faces, then rho_j += lam (F_j -
// F_{j+1}). Sizes around multiples of the block, where the two sums' tails differ.
TEST(StepKernelsTest, FusedUpdateGivesTheThreePassBits) {
  auto blocked_sum = [](const double* x, int n) {
    double acc[32] = {};
    int j = 0;
    for (; j + 32 <= n; j += 32)
      for (int k = 0; k < 32; ++k) acc[k] += x[j + k];
    double s = 0.0;
    for (; j < n; ++j) s += x[j];
    for (double a : acc) s += a;
    return s;
  };
  // 353 ... 1055: tails added in part or all inside the block loop (step_kernels.inc).
  for (int n : {2, 3, 31, 32, 33, 64, 65, 97, 100, 353, 383, 512, 544, 1055}) {
    RoadSpec spec;
    spec.length_m = 10.0 * n;
    spec.cells = n;
    spec.upstream = UpstreamBoundary::kInflow;
    spec.inflow_veh_per_s = 1.7;
    const RoadModel m = BuildRoadModel(spec);
    std::vector<double> rho(n);
    for (int j = 0; j < n; ++j) rho[j] = 0.4 * std::pow(std::sin(0.05 * j * j + 0.3), 2);
    for (Isa isa : AvailableIsas()) {
      RoadData d = InitRoadData(m, rho);
      d.inflow_veh_per_s = spec.inflow_veh_per_s;
      Workspace ws;
      const double dt = 0.9 * m.dx / 30.0;
      KernelsFor(isa).step(m, d, dt, ws);
      const std::vector<double>& f = ws.face_flux;
      std::vector<double> expect = rho;
      for (int j = 0; j < n; ++j) expect[j] += dt / m.dx * (f[j] - f[j + 1]);
      const std::string what = std::string(IsaName(isa)) + " n=" + std::to_string(n);
      ExpectSameBits(d.rho, expect, what + " rho");
      EXPECT_EQ(Bits(d.total_travel_time_veh_s), Bits(blocked_sum(rho.data(), n) * m.dx * dt))
          << what;
      const double faces = blocked_sum(f.data() + 1, n - 1) + 0.5 * (f[0] + f[n]);
      EXPECT_EQ(Bits(d.total_distance_veh_m), Bits(faces * m.dx * dt)) << what;
    }
  }
}

// The stable step's speed bound (step_kernels.inc, MaxSpeedBound) runs independent
// running maxima; it gives the bits of one running max in cell order, from +0.0, on every
// path: with the maximum in the first, a middle and the last cell, in a block and in the
// tail, ties, a zero road (+0.0, -0.0: dt = +inf), and a dynamic zone's speed limit.
TEST(StepKernelsTest, StableDtIsTheSerialMaximumOnEveryPath) {
  for (int n : {2, 3, 31, 32, 33, 100, 512, 517}) {
    RoadSpec spec;
    spec.length_m = 10.0 * n;
    spec.cells = n;
    const RoadModel m = BuildRoadModel(spec);
    std::vector<std::vector<double>> cases;
    for (int peak : {0, n / 2, n - 1}) {
      std::vector<double> g(n);
      for (int j = 0; j < n; ++j) g[j] = 20.0 + 5.0 * std::sin(0.3 * j);
      g[peak] = 40.0 + 1e-13 * peak;
      cases.push_back(g);
    }
    cases.push_back(std::vector<double>(n, 30.0));  // all tied
    std::vector<double> zero(n, 0.0);
    for (int j = 0; j < n; j += 2) zero[j] = -0.0;
    cases.push_back(zero);
    for (bool with_zone : {false, true}) {
      RoadModel mz = m;
      if (with_zone) {
        RoadModel::DynamicZone z;
        z.first_cell = 0;
        z.last_cell = std::min(n, 2);
        z.speed_limit_mps = 35.0;
        mz.dynamic_zones.push_back(z);
      }
      for (const std::vector<double>& g : cases) {
        double ref = 0.0;
        for (double x : g) ref = std::max(ref, x);
        for (const RoadModel::DynamicZone& z : mz.dynamic_zones) {
          ref = std::max(ref, z.speed_limit_mps);
        }
        const double expect = mz.cfl * mz.dx / ref;
        for (Isa isa : AvailableIsas()) {
          RoadData d = InitRoadData(mz, std::vector<double>(n, 0.1));
          d.gamma = g;
          EXPECT_EQ(Bits(KernelsFor(isa).stable_dt(mz, d)), Bits(expect))
              << IsaName(isa) << " n=" << n << " zone=" << with_zone << " max=" << ref;
        }
      }
    }
  }
}

// The AV bound dt <= dx / V is implied by the CFL bound when cfl <= 1 (StableDtKernel skips
// it then): with AVs at, below and above their cells' gamma, in a dynamic zone and at rest,
// every path gives the bits of the loop over the AVs, for cfl 0.5, 0.9, 1 and (a hand-made
// model) 1.5.
TEST(StepKernelsTest, StableDtWithAvsIsTheFullBound) {
  for (double cfl : {0.5, 0.9, 1.0, 1.5}) {
    RoadSpec spec;
    spec.length_m = 3000.0;
    spec.cells = 37;
    spec.zones = {ZoneSpec{1000.0, 1400.0, 17.3, false, {}}};
    RoadModel m = BuildRoadModel(spec);
    m.cfl = cfl;
    RoadData d = InitRoadData(m, std::vector<double>(m.cells, 0.1));
    d.target_speed.assign(m.cells, std::numeric_limits<double>::infinity());
    const double speeds[] = {
        0.0, 5.0, 17.3, 17.3000001, 30.0, 45.0, std::numeric_limits<double>::infinity()};
    for (int k = 0; k < 14; ++k) {
      AvState av;
      av.position_m = 75.0 + 210.0 * k;
      av.max_speed_mps = speeds[k % 7];
      d.avs.push_back(av);
    }
    double expect = m.cfl * m.dx / 30.0;
    for (const AvState& av : d.avs) {
      const int c = AvCell(m, av.position_m);
      const double v = std::min(AvMaxSpeed(d, av, c), d.gamma[c]);
      if (v > 0.0) expect = std::min(expect, m.dx / v);
    }
    if (cfl > 1.0) {
      EXPECT_LT(expect, m.cfl * m.dx / 30.0);  // the AVs bind there
    }
    for (Isa isa : AvailableIsas())
      EXPECT_EQ(Bits(KernelsFor(isa).stable_dt(m, d)), Bits(expect)) << IsaName(isa) << " " << cfl;
  }
}

TEST(StepKernelsTest, UnavailablePathIsRefused) {
  int refused = 0;
  for (Isa isa : {Isa::kBaseline, Isa::kAvx2, Isa::kAvx512, Isa::kNative}) {
    if (IsaAvailable(isa)) continue;
    EXPECT_THROW(KernelsFor(isa), std::invalid_argument) << IsaName(isa);
    ++refused;
  }
  EXPECT_GE(refused, 1);
}

}  // namespace
}  // namespace vsl::model
