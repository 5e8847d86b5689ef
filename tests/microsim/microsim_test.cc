// SUMO runs through libsumo (src/microsim/microsim.h, scenario.h) on short corridors:
// the generated scenario, fuel/MPG on a constant-speed run, determinism, AV control, the
// planner's simulated measurements. Each run takes well under a second.
#include "src/microsim/microsim.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "src/io/config.h"
#include "src/microsim/output.h"
#include "src/model/input_error.h"

namespace vsl::microsim {
namespace {

using ::testing::HasSubstr;

class MicrosimTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string t = ::testing::TempDir() + "/vsl_microsim_test_XXXXXX";
    ASSERT_NE(::mkdtemp(t.data()), nullptr);
    dir_ = t;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // 3 km corridor, zone [2000, 2600], 5 minutes of 1200 veh/h, 10% AVs.
  static MicrosimOptions Short() {
    MicrosimOptions o;
    o.length_m = 3000.0;
    o.zone.start_m = 2000.0;
    o.zone.end_m = 2600.0;
    o.duration_s = 300.0;
    o.demand.times_s = {0.0};
    o.demand.flow_veh_per_h = {1200.0};
    o.demand.av_share = 0.1;
    return o;
  }
  // Runs to the end and returns the metrics.
  RunMetrics Run(const MicrosimOptions& o, int64_t seed) {
    Microsim sim(o, seed, dir_);
    while (!sim.done()) sim.Step();
    return sim.Metrics();
  }
  std::string dir_;
};

TEST_F(MicrosimTest, ScenarioXmlFollowsTheOptions) {
  MicrosimOptions o = Short();
  o.demand.times_s = {0.0, 120.0};
  o.demand.flow_veh_per_h = {600.0, 1800.0};
  o.demand.piece_s = 60.0;
  // Exact piece means of the linear ramp: 900 veh/h over [0, 60), 1500 over [60, 120).
  EXPECT_NEAR(o.demand.MeanFlow(0.0, 60.0), 900.0, 1e-9);
  EXPECT_NEAR(o.demand.MeanFlow(60.0, 120.0), 1500.0, 1e-9);
  // Across the last knot: q(90) = 1500, q(120) = 1800, constant after.
  EXPECT_NEAR(o.demand.MeanFlow(90.0, 150.0), (1500.0 + 1800.0) / 2.0 * 0.5 + 1800.0 * 0.5, 1e-9);
  const std::string r = RoutesXml(o);
  EXPECT_THAT(r, HasSubstr("period=\"exp(0.25)\""));  // 900 veh/h
  EXPECT_THAT(r, HasSubstr("carFollowModel=\"IDM\""));
  EXPECT_THAT(r, HasSubstr("id=\"av\""));
  EXPECT_THAT(r, HasSubstr("probability=\"0.1\""));
  EXPECT_THAT(r, HasSubstr("emissionClass=\"HBEFA3/PC_G_EU4\""));
  EXPECT_THAT(EdgesXml(o), HasSubstr("id=\"zone\""));
  EXPECT_THAT(NodesXml(o), HasSubstr("x=\"2600\""));
}

TEST_F(MicrosimTest, ParseNamesTheKey) {
  const std::string text = "[zone]\nstart_m = 9000.0\nend_m = 8000.0\n";
  io::Config c = io::Config::FromString(text, "m.toml");
  try {
    ParseMicrosimOptions(c);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("zone.end_m"));
    EXPECT_THAT(e.what(), HasSubstr("m.toml"));
  }
  io::Config d = io::Config::FromString("[demand]\narrivals = \"bursty\"\n", "m.toml");
  EXPECT_THROW(ParseMicrosimOptions(d), InputError);
  io::Config e = io::Config::FromString("[observation]\nlatency_s = 90.0\n", "m.toml");
  EXPECT_THROW(ParseMicrosimOptions(e), InputError);  // not a multiple of the interval
}

TEST_F(MicrosimTest, ConstantSpeedRunFuelAndMpg) {
  // Light uniform traffic inserted at the limit on an empty road: every vehicle drives at
  // 30 m/s, the zone never slows down (at most ~3 vehicles in it).
  MicrosimOptions o = Short();
  o.demand.flow_veh_per_h = {360.0};
  o.demand.poisson = false;
  o.demand.av_share = 0.0;
  Microsim sim(o, 1, dir_);
  while (!sim.done()) sim.Step();
  const RunMetrics m = sim.Metrics();
  for (double v : sim.zone_series().speed_limit_mps) EXPECT_DOUBLE_EQ(v, 30.0);
  // IDM's interaction term at a 300 m spacing keeps the cruise ~0.5% below v0.
  EXPECT_NEAR(m.mean_speed_mph, 30.0 / kMpsPerMph, 0.01 * 30.0 / kMpsPerMph);
  EXPECT_LT(m.speed_std_mph, 1.0);
  // VMT = samples x 30 m/s x dt (1% for insertion and departure steps).
  EXPECT_NEAR(m.vmt_mi * kMetersPerMile, m.vehicle_steps * 30.0 * 0.5,
              0.01 * m.vmt_mi * kMetersPerMile);
  EXPECT_NEAR(m.mpg, m.vmt_mi / m.fuel_gal, 1e-9);
  // HBEFA3 PC_G_EU4 at a steady 67 mph: a gasoline car in the 25-50 mpg range.
  EXPECT_GT(m.mpg, 25.0);
  EXPECT_LT(m.mpg, 50.0);
  // 30 vehicles entered in 300 s; those that reached 2600 m (after ~87 s) crossed.
  EXPECT_GT(m.crossings, 15);
  EXPECT_LE(m.crossings, sim.counts().departed);
}

TEST_F(MicrosimTest, SameSeedSameRunOtherSeedOtherRun) {
  const MicrosimOptions o = Short();
  const RunMetrics a = Run(o, 7), b = Run(o, 7), c = Run(o, 8);
  EXPECT_EQ(a.vehicle_steps, b.vehicle_steps);
  EXPECT_EQ(a.crossings, b.crossings);
  EXPECT_DOUBLE_EQ(a.vmt_mi, b.vmt_mi);
  EXPECT_DOUBLE_EQ(a.fuel_gal, b.fuel_gal);
  EXPECT_DOUBLE_EQ(a.speed_std_mph, b.speed_std_mph);
  EXPECT_NE(a.vehicle_steps, c.vehicle_steps);
}

TEST_F(MicrosimTest, OneSimulationPerProcess) {
  const MicrosimOptions o = Short();
  Microsim first(o, 1, dir_);
  EXPECT_THROW(Microsim(o, 2, dir_), std::logic_error);
}

TEST_F(MicrosimTest, AvsFollowTheTargetAndHumansDoNot) {
  MicrosimOptions o = Short();
  o.demand.av_share = 0.2;
  Microsim sim(o, 3, dir_);
  TargetProfile p;
  p.x_m = {0.0, 3000.0};
  p.speed_mps = {12.0, 12.0};
  p.max_headway = {2, 2};
  sim.SetTargets(p);
  while (!sim.done()) sim.Step();
  const AvTracks t = sim.av_tracks();
  ASSERT_GT(t.avs, 0u);
  // After a few seconds on the road every AV drives at or below the 12 m/s target.
  int checked = 0;
  for (std::size_t f = 4; f < t.t_s.size(); ++f)
    for (std::size_t a = 0; a < t.avs; ++a) {
      const double v = t.speed_mps[f * t.avs + a];
      if (std::isnan(v) || std::isnan(t.speed_mps[(f - 4) * t.avs + a])) continue;
      EXPECT_LE(v, 12.0 + 0.2);
      ++checked;
    }
  EXPECT_GT(checked, 10);
  EXPECT_GT(sim.counts().control_calls, 0);
  // The whole stream is slowed behind them: far below the free 30 m/s.
  EXPECT_LT(sim.Metrics().mean_speed_mph, 25.0 / kMpsPerMph);
}

TEST_F(MicrosimTest, SegmentSpeedsAndPingsForThePlanner) {
  MicrosimOptions o = Short();
  o.observation.segment_length_m = 500.0;
  Microsim sim(o, 5, dir_);
  while (sim.time_s() < 120.0) sim.Step();
  std::vector<double> x, v;
  sim.SegmentSpeeds(60.0, &x, &v);
  ASSERT_EQ(x.size(), 6u);
  EXPECT_DOUBLE_EQ(x[0], 250.0);
  for (double s : v) {
    EXPECT_GE(s, 0.0);
    EXPECT_LE(s, 30.0 + 1e-9);
  }
  EXPECT_DOUBLE_EQ(v[5], 30.0);  // nobody reached 2500 m in the first minute: free flow
  EXPECT_THROW(sim.SegmentSpeeds(180.0, &x, &v), std::invalid_argument);  // not elapsed
  const auto pings = sim.Pings(60.0, 120.0);
  for (const auto& p : pings) {
    EXPECT_GT(p.time_s, 60.0);
    EXPECT_LE(p.time_s, 120.0);
    EXPECT_NEAR(std::fmod(p.time_s, 2.0), 0.0, 1e-9);
  }
}

TEST_F(MicrosimTest, RunRecordRoundTripsThroughHdf5) {
  const MicrosimOptions o = Short();
  Microsim sim(o, 1, dir_);
  while (!sim.done()) sim.Step();
  const RunRecord r = MakeRunRecord(sim, "none", 1, 0.5, TargetLog{});
  const std::string path = dir_ + "/r.h5";
  WriteRunH5(path, r, "x = 1\n");
  double wall = 0.0;
  RunCounts k;
  const RunMetrics m = ReadRunMetrics(path, &wall, &k);
  EXPECT_DOUBLE_EQ(m.vmt_mi, r.metrics.vmt_mi);
  EXPECT_EQ(m.crossings, r.metrics.crossings);
  EXPECT_EQ(k.departed, r.counts.departed);
  EXPECT_DOUBLE_EQ(wall, 0.5);
}

}  // namespace
}  // namespace vsl::microsim
