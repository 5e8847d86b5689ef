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
#include "src/io/hdf5_io.h"
#include "src/microsim/output.h"
#include "src/util/input_error.h"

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
  // Runs with every AV given a constant 12 m/s target at gap setting 2 to the end; checks
  // that after a few seconds on the road every AV drives at or below 12 + slack m/s.
  static void RunAtTwelve(Microsim& sim, double slack) {
    TargetProfile p;
    p.x_m = {0.0, 3000.0};
    p.speed_mps = {12.0, 12.0};
    p.max_headway = {2, 2};
    sim.SetTargets(p);
    while (!sim.done()) sim.Step();
    const AvTracks t = sim.av_tracks();
    ASSERT_GT(t.avs, 0u);
    int checked = 0;
    for (std::size_t f = 4; f < t.t_s.size(); ++f)
      for (std::size_t a = 0; a < t.avs; ++a) {
        const double v = t.speed_mps[f * t.avs + a];
        if (std::isnan(v) || std::isnan(t.speed_mps[(f - 4) * t.avs + a])) continue;
        EXPECT_LE(v, 12.0 + slack);
        ++checked;
      }
    EXPECT_GT(checked, 10);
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
    EXPECT_THAT(e.what(), HasSubstr("m.toml:3: key 'zone.end_m'"));  // file, line, key
  }
  // The new tables follow the same rule: file, line and key of the bad value.
  const std::pair<const char*, const char*> bad[] = {
      {"[human_noise]\nmodel = \"wiener\"\n", "m.toml:2: key 'human_noise.model'"},
      {"[human_noise]\nmodel = \"eidm\"\nsigma_gap = 2.0\n",
       "m.toml:3: key 'human_noise.sigma_gap'"},
      {"[av_controller]\nmode = \"pid\"\n", "m.toml:2: key 'av_controller.mode'"},
      {"[av_controller]\nstandstill_gaps_m = [6.0, 5.0, 4.0]\n",
       "m.toml:2: key 'av_controller.standstill_gaps_m'"},
      {"[av_controller]\nband_decels_mps2 = [1.0, 1.0]\n",
       "m.toml:2: key 'av_controller.band_decels_mps2'"},
      {"[av_controller]\nrelease_region_m = [8500.0]\n",
       "m.toml:2: key 'av_controller.release_region_m'"},
      {"[av_controller]\nrelease_region_m = [8500.0, 8000.0]\n",
       "m.toml:2: key 'av_controller.release_region_m'"},
      {"[av_controller]\nrelease_region_m = [-1.0, 8000.0]\n",
       "m.toml:2: key 'av_controller.release_region_m'"},
      {"[corridor]\nlanes = 0\n", "m.toml:2: key 'corridor.lanes'"},
      {"[ramps]\nenabled = true\non_length_m = -5.0\n", "m.toml:3: key 'ramps.on_length_m'"},
      {"[ramps]\nenabled = true\non_length_m = 9500.0\n", "m.toml:3: key 'ramps.on_length_m'"},
      {"[ramps]\nenabled = true\noff_share = 1.0\n", "m.toml:3: key 'ramps.off_share'"},
      {"[ramps]\nenabled = true\non_flow_veh_per_h = [1.0, 2.0]\n",
       "key 'ramps.on_flow_veh_per_h'"},
      {"[av]\nprobe_speeds_mps = [5.0, -1.0]\n", "m.toml:2: key 'av.probe_speeds_mps'"},
      {"[output]\ncongested_window_s = [600.0, 100.0]\n",
       "m.toml:2: key 'output.congested_window_s'"},
      {"[output]\nav_frame_range_m = 250.0\n", "m.toml:2: key 'output.av_frame_range_m'"},
      // The authors' zone law, the platoon and the paper's metrics (issue 25).
      {"[zone]\nlaw = \"idm\"\n", "m.toml:2: key 'zone.law'"},
      {"[zone]\nlaw = \"idm_equilibrium\"\ncoefficient = 1.5\n",
       "m.toml:3: key 'zone.coefficient'"},
      {"[zone]\nlaw = \"idm_equilibrium\"\nforced_decel_mps2 = 0.0\n",
       "m.toml:3: key 'zone.forced_decel_mps2'"},
      {"[zone]\navs_controlled = 1\n", "m.toml:2: key 'zone.avs_controlled'"},
      {"[demand]\nmode = \"closed\"\n", "m.toml:2: key 'demand.mode'"},
      {"[demand]\nmode = \"platoon\"\nplatoon_vehicles = 0\n",
       "m.toml:3: key 'demand.platoon_vehicles'"},
      {"[demand]\nmode = \"platoon\"\nplatoon_speed_mps = -20.0\n",
       "m.toml:3: key 'demand.platoon_speed_mps'"},
      {"[demand]\nmode = \"platoon\"\nplatoon_time_gap_s = 0.0\n",
       "m.toml:3: key 'demand.platoon_time_gap_s'"},
      {"[output]\nenergy_model = \"vt-cpfm\"\n", "m.toml:2: key 'output.energy_model'"},
      {"[output]\npaper_table = \"yes\"\n", "m.toml:2: key 'output.paper_table'"},
  };
  for (const auto& [toml, want] : bad) {
    io::Config k = io::Config::FromString(toml, "m.toml");
    try {
      ParseMicrosimOptions(k);
      ADD_FAILURE() << "no error for " << toml;
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr(want)) << toml;
    }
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

TEST_F(MicrosimTest, IdmEquilibriumZoneForcesBrakingAtAndAboveItsLimit) {
  // The authors' law (zone_law.h, issue 25) on a 2 km road, zone [1000, 1600]: a platoon of
  // 3 AVs (uncontrolled: they drive as the IDM humans) 200 m apart enters at 30 m/s. With at
  // most 3 vehicles in the zone V_BN = 0.6 v_e(n / 600 m) is about 19.8 m/s. Every step a
  // vehicle in the zone starts at or above V_BN it must lose exactly forced_decel dt (its
  // leader is far: min(IDM, -1) = -1); below V_BN it drives its IDM (free road:
  // it accelerates).
  MicrosimOptions o;
  o.length_m = 2000.0;
  o.speed_limit_mps = 33.0;
  o.step_length_s = 0.1;
  o.duration_s = 120.0;
  o.zone.start_m = 1000.0;
  o.zone.end_m = 1600.0;
  o.zone.kind = ZoneLawKind::kIdmEquilibrium;
  o.zone.coefficient = 0.6;
  o.zone.forced_decel_mps2 = 1.0;
  o.human = IdmDriver{1.3, 2.0, 1.0, 2.0, 4.0, 4.0, 1.0, 0.0, "HBEFA3/PC_G_EU4"};
  o.av.tau_by_gap_s = {1.0, 1.5, 2.0};
  o.demand.platoon = true;
  o.demand.platoon_vehicles = 3;
  o.demand.platoon_speed_mps = 30.0;
  o.demand.platoon_time_gap_s = (200.0 - 4.0) / 30.0;
  o.demand.av_share = 1.0;
  o.output.av_sample_s = 0.1;
  o.observation.interval_s = 60.0;
  Microsim sim(o, 1, dir_);
  while (!sim.done()) sim.Step();
  const AvTracks t = sim.av_tracks();
  ASSERT_EQ(t.avs, 3u);
  const ZoneSeries& z = sim.zone_series();
  ASSERT_EQ(z.t_s.size(), t.t_s.size());
  int forced = 0, free_ = 0;
  for (std::size_t f = 0; f + 1 < t.t_s.size(); ++f) {
    // zone_series()[f + 1] is the law before the step that ends at t_s[f + 1].
    const double v_bn = z.speed_limit_mps[f + 1];
    for (std::size_t a = 0; a < t.avs; ++a) {
      const double x = t.position_m[f * t.avs + a], v = t.speed_mps[f * t.avs + a];
      const double v_next = t.speed_mps[(f + 1) * t.avs + a];
      if (std::isnan(x) || std::isnan(v_next) || x < 1000.0 || x >= 1600.0) continue;
      if (v >= v_bn) {
        EXPECT_NEAR(v_next, v - 0.1, 1e-9) << "t=" << t.t_s[f] << " av " << a;
        ++forced;
      } else {
        EXPECT_GT(v_next, v) << "t=" << t.t_s[f] << " av " << a;
        ++free_;
      }
    }
  }
  EXPECT_GT(forced, 100);  // ~10 s of braking from 30 to ~19.8 m/s, per vehicle
  EXPECT_GT(free_, 20);
  EXPECT_GT(sim.counts().zone_forced_steps, 100);
  EXPECT_EQ(sim.counts().collisions, 0);
  // V_BN itself: 0.6 v_e(n / 600 m) at the zone's count.
  for (std::size_t i = 0; i < z.t_s.size(); i += 50)
    EXPECT_DOUBLE_EQ(z.speed_limit_mps[i],
                     0.6 * HumanEquilibrium(o).SpeedAt(z.vehicles[i] / 600.0));
}

TEST_F(MicrosimTest, PlatoonDemandInsertsItsVehiclesAtItsHeadway) {
  MicrosimOptions o = Short();
  o.demand.platoon = true;
  o.demand.platoon_vehicles = 5;
  o.demand.platoon_speed_mps = 20.0;
  o.demand.platoon_time_gap_s = 1.1;
  const std::string xml = RoutesXml(o);
  // headway (1.1 x 20 + 5) / 20 = 1.35 s.
  EXPECT_THAT(xml, HasSubstr("<vehicle id=\"p0\" type=\"mix\" route=\"corridor\" depart=\"0\""));
  EXPECT_THAT(xml, HasSubstr("<vehicle id=\"p4\" type=\"mix\" route=\"corridor\" depart=\"5.4\""));
  EXPECT_THAT(xml, HasSubstr("departSpeed=\"20\""));
  EXPECT_THAT(xml, ::testing::Not(HasSubstr("<flow")));
  EXPECT_NEAR(o.demand.PlatoonRate(1.0, o.human.length_m), 1.0 / 1.35, 1e-12);
  EXPECT_EQ(o.demand.PlatoonRate(7.0, o.human.length_m), 0.0);
  const RunMetrics m = Run(o, 1);
  EXPECT_EQ(m.crossings_up, 5);
}

TEST_F(MicrosimTest, InsertionBacklogWaitIsCounted) {
  // One lane at 4000 veh/h for 2 minutes: more than SUMO can insert, so a backlog builds.
  // Its wait is the integral of the backlog (metrics.h), at least the end backlog's share of
  // the last step, and zero when the demand fits.
  MicrosimOptions o = Short();
  o.duration_s = 120.0;
  o.demand.flow_veh_per_h = {4000.0};
  o.demand.poisson = false;
  {
    Microsim sim(o, 1, dir_);  // libsumo: one simulation at a time
    while (!sim.done()) sim.Step();
    const RunMetrics m = sim.Metrics();
    ASSERT_GT(sim.counts().pending_end, 10);
    EXPECT_GT(m.insertion_wait_veh_h, sim.counts().pending_end * 0.5 / 3600.0);
    // The backlog grows about linearly: its wait is below the end backlog times the run.
    EXPECT_LT(m.insertion_wait_veh_h, sim.counts().pending_end * 120.0 / 3600.0);
    EXPECT_NEAR(m.total_time_veh_h, m.vht_h + m.insertion_wait_veh_h, 1e-12);
  }
  MicrosimOptions light = Short();
  light.duration_s = 120.0;
  light.demand.flow_veh_per_h = {600.0};
  light.demand.poisson = false;
  EXPECT_EQ(Run(light, 1).insertion_wait_veh_h, 0.0);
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
  RunAtTwelve(sim, 0.2);
  EXPECT_GT(sim.counts().control_calls, 0);
  // The whole stream is slowed behind them: far below the free 30 m/s.
  EXPECT_LT(sim.Metrics().mean_speed_mph, 25.0 / kMpsPerMph);
}

TEST_F(MicrosimTest, FollowerStopperDrivesTheAvsSafely) {
  // The same run as above under the FollowerStopper: the AVs hold the 12 m/s target (plus at
  // most the catch-up speed), brake no harder than their vType's decel outside the failsafe,
  // nobody collides.
  MicrosimOptions o = Short();
  o.demand.av_share = 0.2;
  o.av_controller.mode = AvControlMode::kFollowerStopper;
  Microsim sim(o, 3, dir_);
  RunAtTwelve(sim, o.av_controller.catch_up_speed_mps + 1e-6);
  const RunCounts& k = sim.counts();
  EXPECT_GT(k.control_calls, 1000);  // one setSpeed per AV and step
  EXPECT_EQ(k.collisions, 0);
  // Harder than b only where the failsafe handed the AV to SUMO's car following.
  EXPECT_LE(k.emergency_braking_av, k.failsafe_steps);
  if (k.failsafe_steps == 0) {
    EXPECT_LE(k.max_decel_av_mps2, o.human.decel_mps2 + 1e-6);
  }
  EXPECT_EQ(k.emergency_braking_severe, 0);
  EXPECT_LT(sim.Metrics().mean_speed_mph, 25.0 / kMpsPerMph);
}

TEST_F(MicrosimTest, AvsDriveAsHumansInTheReleaseRegion) {
  // The FollowerStopper run above with av_controller.release_region_m = [1500, 3000): before
  // 1500 m the AVs hold the 12 m/s target, inside the region their vType's car following
  // takes them back towards the 30 m/s limit.
  MicrosimOptions o = Short();
  o.demand.av_share = 0.2;
  o.av_controller.mode = AvControlMode::kFollowerStopper;
  o.av_controller.release_region_m = {1500.0, 3000.0};
  Microsim sim(o, 3, dir_);
  TargetProfile p;
  p.x_m = {0.0, 3000.0};
  p.speed_mps = {12.0, 12.0};
  p.max_headway = {2, 2};
  sim.SetTargets(p);
  while (!sim.done()) sim.Step();
  const AvTracks t = sim.av_tracks();
  ASSERT_GT(t.avs, 0u);
  int before = 0, released_fast = 0;
  double fastest_before = 0.0;
  for (std::size_t f = 4; f < t.t_s.size(); ++f)
    for (std::size_t a = 0; a < t.avs; ++a) {
      const double v = t.speed_mps[f * t.avs + a], x = t.position_m[f * t.avs + a];
      if (std::isnan(v) || std::isnan(t.speed_mps[(f - 4) * t.avs + a])) continue;
      if (x < 1500.0) {
        fastest_before = std::max(fastest_before, v);
        ++before;
      } else if (x > 2200.0 && v > 20.0) {
        ++released_fast;  // 12 -> 20 m/s at a = 1 m/s^2 takes 128 m
      }
    }
  EXPECT_GT(before, 10);
  EXPECT_LE(fastest_before, 12.0 + o.av_controller.catch_up_speed_mps + 1e-6);
  EXPECT_GT(released_fast, 10);
  EXPECT_EQ(sim.counts().collisions, 0);
  // Outside the region the AV is driven again: the helper's interval is half-open.
  EXPECT_FALSE(InReleaseRegion(o.av_controller, 1499.9));
  EXPECT_TRUE(InReleaseRegion(o.av_controller, 1500.0));
  EXPECT_FALSE(InReleaseRegion(o.av_controller, 3000.0));
  EXPECT_FALSE(InReleaseRegion(VehicleControllerOptions{}, 1500.0));  // empty: nowhere
}

TEST_F(MicrosimTest, FourLaneWeaveBuildsFromItsConfigAndConservesVehicles) {
  // configs/microsim_4lane.toml, shortened: 3 km, the weave at [2000, 2600] m, 8 minutes.
  const std::string path = std::string(VSL_SOURCE_DIR) + "/configs/microsim_4lane.toml";
  io::Config c = io::Config::LoadFile(
      path, {"corridor.length_m=3000", "zone.start_m=2000", "zone.end_m=2600", "sim.duration_s=480",
             "output.congested_window_s=[120,480]", "ramps.off_share=0.2",
             "ramps.on_flow_veh_per_h=[900]", "demand.av_share=0.1"});
  const MicrosimOptions o = ParseMicrosimOptions(c);
  ASSERT_EQ(o.lanes, 4);
  ASSERT_TRUE(o.ramps.enabled);
  EXPECT_THAT(EdgesXml(o), HasSubstr("id=\"zone\" from=\"n1\" to=\"n2\" numLanes=\"5\""));
  EXPECT_THAT(EdgesXml(o), HasSubstr("id=\"on\" from=\"r0\" to=\"n1\" numLanes=\"1\""));
  EXPECT_THAT(ConnectionsXml(o), HasSubstr("from=\"zone\" to=\"off\" fromLane=\"0\" toLane=\"0\""));
  EXPECT_THAT(RoutesXml(o), HasSubstr("<routeDistribution id=\"corridor\">"));
  Microsim sim(o, 2, dir_);
  while (!sim.done()) sim.Step();
  const RunCounts& k = sim.counts();
  // Inserted = arrived + on the road, in SUMO's own counts and in ours, ramps included.
  EXPECT_EQ(k.sumo_departed, k.sumo_arrived + k.running_end);
  EXPECT_EQ(k.departed, k.sumo_departed);
  EXPECT_EQ(k.arrived, k.sumo_arrived);
  EXPECT_GT(k.on_ramp_departed, 60);  // ~900 veh/h x 8 min
  EXPECT_GT(k.off_ramp_arrived, 50);  // ~20% of the mainline that reached the zone
  EXPECT_EQ(k.collisions, 0);
  const RunMetrics m = sim.Metrics();
  // Mainline into the zone + on-ramp = out of it (down + off) + stored, at every probe the
  // counts are of this size: the exits leave between the middle and the end.
  EXPECT_GT(m.crossings_mid, m.crossings);
  EXPECT_GT(m.crossings_up, 0);
  EXPECT_NEAR(static_cast<double>(m.crossings_mid - m.crossings),
              static_cast<double>(k.off_ramp_arrived), 40.0);
  // The corridor's cells hold all four lanes: density up to well above one lane's.
  double kmax = 0.0;
  for (double d : sim.edie().Density()) kmax = std::max(kmax, d);
  EXPECT_GT(kmax, 0.03);
}

TEST_F(MicrosimTest, SlowAvsDoNotLockTheWeave) {
  // Issue 16: a dense four-lane weave (30% exits, 1500 veh/h merging, 20% AVs) with the AVs
  // commanded to 8 m/s from 1.6 km on (the weave and its approach; 30 m/s before), 10
  // minutes. An exiting or merging AV is released while SUMO's LC2013 wants its mandatory
  // lane change (microsim.h, "Mandatory lane changes"). Without that, a commanded merging
  // AV drove to the very end of the auxiliary lane and stood there beside an exiter stopped
  // at the end of lane 1, each wanting the other's lane, for good (teleports are off): on
  // this seed 13 vehicles left by the off-ramp, the heads of the zone's queues had waited
  // 168-380 s and 475 vehicles stood at the end; with it 89, under a minute, 92.
  const std::string path = std::string(VSL_SOURCE_DIR) + "/configs/microsim_4lane.toml";
  io::Config c = io::Config::LoadFile(
      path, {"corridor.length_m=3000", "zone.start_m=2000", "zone.end_m=2600", "sim.duration_s=600",
             "output.congested_window_s=[120,600]", "ramps.off_share=0.3",
             "ramps.on_flow_veh_per_h=[1500]", "demand.av_share=0.2",
             "demand.flow_veh_per_h=[6000.0, 6000.0, 6000.0, 6000.0, 6000.0, 6000.0]",
             // the controller this lock was found with (the config ships the gap opener)
             "av_controller.mode=\"follower_stopper\""});
  const MicrosimOptions o = ParseMicrosimOptions(c);
  ASSERT_EQ(o.av_controller.mode, AvControlMode::kFollowerStopper);
  Microsim sim(o, 1, dir_);
  TargetProfile p;
  p.x_m = {0.0, 1500.0, 1600.0, 3000.0};
  p.speed_mps = {30.0, 30.0, 8.0, 8.0};
  p.max_headway = {0, 0, 0, 0};
  sim.SetTargets(p);
  while (!sim.done()) sim.Step();
  const RunCounts& k = sim.counts();
  EXPECT_GT(k.lane_change_steps, 0);
  EXPECT_EQ(k.collisions, 0);
  EXPECT_GT(k.off_ramp_arrived, 50);
  EXPECT_LT(k.halted_end, 200);
  // Nobody stands at the head of a queue in the weave or on the on-ramp for minutes.
  const LaneSeries& ls = sim.lane_series();
  for (const StandstillVehicle& v : sim.Standstill(1)) {
    const std::string& lane = ls.lane_ids[static_cast<std::size_t>(v.lane)];
    if (lane.rfind("zone_", 0) == 0 || lane == "on_0") {
      EXPECT_LT(v.waiting_s, 120.0) << lane << " " << v.id << " " << v.to_lane_end_m;
    }
  }
  // The lane series: one column per lane (4 + 5 + 4 + 1 + 1), one row per minute; a lane's
  // vehicles bound its halting ones.
  ASSERT_EQ(ls.lane_ids.size(), 15u);
  EXPECT_EQ(ls.lane_ids[4], "zone_0");
  ASSERT_EQ(ls.t_s.size(), 10u);
  ASSERT_EQ(ls.vehicles.size(), 150u);
  double zone_halting = 0.0;
  for (std::size_t i = 0; i < ls.vehicles.size(); ++i) {
    EXPECT_LE(ls.halting[i], ls.vehicles[i] + 1e-9);
    EXPECT_GE(ls.halting[i], 0.0);
    if (i % 15 >= 4 && i % 15 <= 8) zone_halting += ls.halting[i];
  }
  EXPECT_GT(zone_halting, 0.0);  // the weave does queue: the series sees it
}

TEST_F(MicrosimTest, AvFrameCellsSeeTheIdmPlatoonBehindAProbeAv) {
  // One lane, every AV a probe at 8 m/s: nobody passes it, so where the platoon right behind
  // it drives at its speed, its spacing is the IDM equilibrium at that speed,
  //   h = l + (s0 + w T) / sqrt(1 - (w / v0)^delta)   (Treiber & Kesting 2013, eq. 11.21).
  MicrosimOptions o = Short();
  o.length_m = 4000.0;
  o.zone.start_m = 3300.0;
  o.zone.end_m = 3900.0;
  o.duration_s = 600.0;
  o.demand.av_share = 0.05;
  o.av.probe_speeds_mps = {8.0};
  Microsim sim(o, 4, dir_);
  EXPECT_THROW(sim.SetTargets(TargetProfile{}), std::logic_error);  // probes fix the targets
  while (!sim.done()) sim.Step();
  const IdmDriver& d = o.human;
  int behind = 0;
  for (const AvFrameCell& c : sim.av_frame_cells()) {
    EXPECT_DOUBLE_EQ(c.target_mps, 8.0);
    EXPECT_LE(c.av_speed_mps, 8.0 + 1e-6);
    // Relative distance summed per sample = distance - the AV's step: flow - w k up to the
    // AV's speed changes within the bin.
    EXPECT_NEAR(c.relative_flow_veh_per_s, c.flow_veh_per_s - c.av_speed_mps * c.density_veh_per_m,
                0.05);
    if (!(c.xi_m < 0.0 && c.xi_m > -100.0 && c.density_veh_per_m > 0.0 && c.av_time_s >= 55.0))
      continue;
    const double w = c.av_speed_mps, v = c.flow_veh_per_s / c.density_veh_per_m;
    if (std::fabs(v - w) > 0.2 || w < 7.0) continue;  // not (yet) a steady platoon
    const double se = (d.min_gap_m + w * d.tau_s) / std::sqrt(1.0 - std::pow(w / 30.0, d.delta));
    EXPECT_NEAR(1.0 / c.density_veh_per_m, d.length_m + se, 0.1 * (d.length_m + se));
    ++behind;
  }
  EXPECT_GT(behind, 3);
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
  int with_gap = 0;
  for (const auto& p : pings) {
    EXPECT_GT(p.time_s, 60.0);
    EXPECT_LE(p.time_s, 120.0);
    EXPECT_NEAR(std::fmod(p.time_s, 2.0), 0.0, 1e-9);
    // The AV radar (issue 27): a bumper-to-bumper gap within range, or none.
    if (std::isfinite(p.gap_m)) {
      ++with_gap;
      EXPECT_GE(p.gap_m, 0.0);
      EXPECT_LE(p.gap_m, kRadarRangeM);
    }
  }
  if (!pings.empty()) {
    EXPECT_GT(with_gap, 0);
  }
}

TEST_F(MicrosimTest, RunRecordRoundTripsThroughHdf5) {
  MicrosimOptions o = Short();
  o.output.congested_window_s = {100.0, 300.0};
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
  EXPECT_EQ(m.zone_window_steps, r.metrics.zone_window_steps);
  EXPECT_EQ(m.zone_congested_steps, r.metrics.zone_congested_steps);
  EXPECT_DOUBLE_EQ(m.zone_congested_share, r.metrics.zone_congested_share);
  // The share is the zone record's: the steps of the window whose limit was the congested one.
  int64_t window = 0, congested = 0;
  for (std::size_t i = 0; i < r.zone.t_s.size(); ++i) {
    if (!(r.zone.t_s[i] >= o.output.congested_window_s[0] &&
          r.zone.t_s[i] < o.output.congested_window_s[1]))
      continue;
    ++window;
    if (r.zone.speed_limit_mps[i] <= o.zone.congested_speed_limit_mps) ++congested;
  }
  EXPECT_GT(window, 0);
  EXPECT_EQ(r.metrics.zone_window_steps, window);
  EXPECT_EQ(r.metrics.zone_congested_steps, congested);
  EXPECT_EQ(k.departed, r.counts.departed);
  EXPECT_EQ(k.halted_end, r.counts.halted_end);
  EXPECT_DOUBLE_EQ(wall, 0.5);
  // The lane record: one column per lane of the one-lane corridor's three edges, one row per
  // Edie minute, the ids in an attribute.
  const io::H5File f = io::H5File::Open(path);
  const io::H5Dataset h = f.ReadDataset("/lanes/halting");
  ASSERT_EQ(h.dims.size(), 2u);
  EXPECT_EQ(h.dims[0], r.lane_series.t_s.size());
  EXPECT_EQ(h.dims[1], 3u);
  EXPECT_EQ(f.ReadStringAttr("/lanes", "lane_ids"), "up_0 zone_0 down_0");
  EXPECT_EQ(f.ReadDataset("/lanes/vehicles").data, r.lane_series.vehicles);
  EXPECT_EQ(f.ReadTable("/standstill").rows.size(), r.standstill.size());
}

}  // namespace
}  // namespace vsl::microsim
