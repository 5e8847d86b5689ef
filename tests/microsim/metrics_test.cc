// Fuel / MPG / VMT bookkeeping (src/microsim/metrics.h) on a synthetic constant-speed run.
#include "src/microsim/metrics.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace vsl::microsim {
namespace {

TEST(MetricsTest, ConstantSpeedRunByHand) {
  // 10 vehicles at 20 m/s for 600 s in steps of 0.5 s, each burning 1500 mg/s; 30 cross
  // the zone end.
  MetricsAccumulator acc;
  for (int s = 0; s < 1200; ++s)
    for (int v = 0; v < 10; ++v) acc.AddSample(20.0, 10.0, 0.5, 1500.0);
  for (int i = 0; i < 30; ++i) acc.AddCrossing(Probe::kDownstream, 10.0 * i, 0.5);
  const RunMetrics m = acc.Finish(600.0);
  const double meters = 10 * 600.0 * 20.0;
  EXPECT_NEAR(m.vmt_mi, meters / 1609.344, 1e-9);
  const double grams = 10 * 600.0 * 1500.0 / 1000.0;  // 9 kg of gasoline
  const double gallons = grams / 742.0 / 3.785411784;
  EXPECT_NEAR(m.fuel_gal, gallons, 1e-12);
  EXPECT_NEAR(m.mpg, m.vmt_mi / gallons, 1e-9);
  EXPECT_NEAR(m.mean_speed_mph, 20.0 / 0.44704, 1e-9);
  EXPECT_NEAR(m.speed_std_mph, 0.0, 1e-9);
  EXPECT_NEAR(m.throughput_veh_per_h, 30 * 6.0, 1e-9);
  EXPECT_EQ(m.vehicle_steps, 12000);
  EXPECT_NEAR(m.vht_h, 10 * 600.0 / 3600.0, 1e-12);
}

TEST(MetricsTest, MeanSpeedIsDistanceOverTimeAndStdIsOverSamples) {
  MetricsAccumulator acc;
  // Half the samples at 10 m/s, half at 30 m/s: std 10 m/s, mean 20 m/s.
  for (int i = 0; i < 100; ++i) {
    acc.AddSample(10.0, 5.0, 0.5, 0.0);
    acc.AddSample(30.0, 15.0, 0.5, 0.0);
  }
  const RunMetrics m = acc.Finish(50.0);
  EXPECT_NEAR(m.mean_speed_mph, 20.0 / 0.44704, 1e-9);
  EXPECT_NEAR(m.speed_std_mph, 10.0 / 0.44704, 1e-9);
  EXPECT_EQ(m.mpg, 0.0);  // no fuel: MPG undefined, reported 0
}

TEST(MetricsTest, MachineReadableLine) {
  RunMetrics m;
  m.throughput_veh_per_h = 1492.4;
  m.mpg = 45.16;
  m.fuel_gal = 163.57;
  m.vmt_mi = 7387.13;
  m.mean_speed_mph = 40.92;
  m.speed_std_mph = 20.81;
  EXPECT_EQ(FormatMetricsLine("none", m),
            "controller=none throughput_veh_per_h=1492.40 mpg=45.16 fuel_gal=163.57 "
            "vmt_mi=7387.13 mean_speed_mph=40.92 speed_std_mph=20.81 "
            "throughput_up_veh_per_h=0.00 throughput_mid_veh_per_h=0.00 "
            "throughput_congested_veh_per_h=0.00 zone_congested_share=0.0000 "
            "throughput_interval_veh_per_h=0.00 throughput_up_interval_veh_per_h=0.00 "
            "throughput_mid_interval_veh_per_h=0.00 energy_model=hbefa3 "
            "insertion_wait_veh_h=0.000 total_time_veh_h=0.000");
  m.zone_congested_share = 0.25;
  EXPECT_THAT(FormatMetricsLine("none", m), ::testing::HasSubstr(" zone_congested_share=0.2500 "));
  m.energy_model = EnergyModel::kPfm2019Rav4;
  EXPECT_THAT(FormatMetricsLine("none", m), ::testing::HasSubstr(" energy_model=pfm2019rav4 "));
}

TEST(MetricsTest, InsertionWaitCountsTheDemandKeptOut) {
  // 2 vehicles on the road for 100 steps of 0.5 s (VHT 100 / 3600 h); a backlog of 10 for
  // the first 60 steps, then 4: wait (10 x 60 + 4 x 40) x 0.5 s = 380 veh s.
  MetricsAccumulator acc;
  for (int k = 0; k < 100; ++k) {
    acc.AddSample(20.0, 10.0, 0.5, 0.0);
    acc.AddSample(20.0, 10.0, 0.5, 0.0);
    acc.AddInsertionWait(k < 60 ? 10 : 4, 0.5);
  }
  const RunMetrics m = acc.Finish(50.0);
  EXPECT_NEAR(m.insertion_wait_veh_h, 380.0 / 3600.0, 1e-12);
  EXPECT_NEAR(m.total_time_veh_h, 100.0 / 3600.0 + 380.0 / 3600.0, 1e-12);
  EXPECT_THAT(FormatMetricsLine("x", m),
              ::testing::EndsWith(" insertion_wait_veh_h=0.106 total_time_veh_h=0.133"));
}

TEST(MetricsTest, CrossingIntervalThroughputByHand) {
  // The authors' definition (metrics.h): a platoon of 11 vehicles crosses the zone end in
  // the steps that end at 100, 102, ..., 120 s (dt 0.5): first downstream at 100 s, last
  // upstream at 119.5 s, 11 / 19.5 s = 2030.77 veh/h; the count over a 600 s run is
  // 11 / 600 s = 66 veh/h.
  MetricsAccumulator acc;
  for (int i = 0; i <= 10; ++i) acc.AddCrossing(Probe::kDownstream, 100.0 + 2.0 * i, 0.5);
  // Two at the zone start, 30 s apart: 2 / 29.5 s.
  acc.AddCrossing(Probe::kUpstream, 50.0, 0.5);
  acc.AddCrossing(Probe::kUpstream, 80.0, 0.5);
  // One at the middle: undefined, reported 0.
  acc.AddCrossing(Probe::kMiddle, 60.0, 0.5);
  const RunMetrics m = acc.Finish(600.0);
  EXPECT_NEAR(m.throughput_interval_veh_per_h, 11.0 * 3600.0 / 19.5, 1e-9);
  EXPECT_NEAR(m.throughput_veh_per_h, 66.0, 1e-9);
  EXPECT_NEAR(m.throughput_up_interval_veh_per_h, 2.0 * 3600.0 / 29.5, 1e-9);
  EXPECT_EQ(m.throughput_mid_interval_veh_per_h, 0.0);
}

TEST(MetricsTest, PfmFuelIsTheModelsRateOverTheSteps) {
  // 4 vehicle-steps of 0.1 s: two at 30 m/s cruising, two at 10 m/s accelerating at 1 m/s^2.
  MetricsAccumulator acc;
  acc.SetEnergyModel(EnergyModel::kPfm2019Rav4);
  acc.AddSample(30.0, 3.0, 0.1, 99999.0, 0.0);  // SUMO's rate is ignored
  acc.AddSample(30.0, 3.0, 0.1, 99999.0, 0.0);
  acc.AddSample(10.0, 1.0, 0.1, 99999.0, 1.0);
  acc.AddSample(10.0, 1.0, 0.1, 99999.0, 1.0);
  const RunMetrics m = acc.Finish(0.2);
  const double grams =
      0.2 * (Pfm2019Rav4FuelGramsPerSecond(30.0, 0.0) + Pfm2019Rav4FuelGramsPerSecond(10.0, 1.0));
  EXPECT_NEAR(m.fuel_gal, grams * 1.268 / 3600.0, 1e-15);
  EXPECT_NEAR(m.mpg, (8.0 / 1609.344) / m.fuel_gal, 1e-9);
  EXPECT_EQ(m.energy_model, EnergyModel::kPfm2019Rav4);
}

TEST(MetricsTest, ZoneCongestedShareCountsTheWindowsSteps) {
  // Steps of 0.5 s over 600 s; window [120, 480): 720 steps. The law is congested on
  // [100, 200) and [400, 500): inside the window that is [120, 200) and [400, 480), 320 steps.
  MetricsAccumulator acc;
  acc.SetCongestedWindow(120.0, 480.0);
  for (int k = 0; k < 1200; ++k) {
    const double t = 0.5 * k;
    acc.AddZoneState(t, (t >= 100.0 && t < 200.0) || (t >= 400.0 && t < 500.0));
  }
  const RunMetrics m = acc.Finish(600.0);
  EXPECT_EQ(m.zone_window_steps, 720);
  EXPECT_EQ(m.zone_congested_steps, 320);
  EXPECT_DOUBLE_EQ(m.zone_congested_share, 320.0 / 720.0);
  // No window (the default): no step counted, share 0.
  MetricsAccumulator none;
  none.AddZoneState(10.0, true);
  EXPECT_EQ(none.Finish(600.0).zone_window_steps, 0);
  EXPECT_EQ(none.Finish(600.0).zone_congested_share, 0.0);
}

TEST(MetricsTest, ZoneProbesAndCongestedWindow) {
  // 600 s run; window [120, 480): 360 s. Crossings every 10 s at each probe.
  MetricsAccumulator acc;
  acc.SetCongestedWindow(120.0, 480.0);
  for (int i = 0; i < 60; ++i) {
    acc.AddCrossing(Probe::kUpstream, 10.0 * i, 0.5);
    if (i % 2 == 0) acc.AddCrossing(Probe::kMiddle, 10.0 * i, 0.5);
    if (i % 3 == 0) acc.AddCrossing(Probe::kDownstream, 10.0 * i, 0.5);
  }
  const RunMetrics m = acc.Finish(600.0);
  EXPECT_NEAR(m.throughput_up_veh_per_h, 60 * 6.0, 1e-9);
  EXPECT_NEAR(m.throughput_mid_veh_per_h, 30 * 6.0, 1e-9);
  EXPECT_NEAR(m.throughput_veh_per_h, 20 * 6.0, 1e-9);
  // Downstream crossings at t = 0, 30, ..., 570: those in [120, 480) are 120..450 (12).
  EXPECT_EQ(m.crossings_congested, 12);
  EXPECT_NEAR(m.throughput_congested_veh_per_h, 12 * 3600.0 / 360.0, 1e-9);
  // A run that stops inside the window divides by the part that elapsed.
  MetricsAccumulator b;
  b.SetCongestedWindow(120.0, 480.0);
  b.AddCrossing(Probe::kDownstream, 150.0, 0.5);
  EXPECT_NEAR(b.Finish(300.0).throughput_congested_veh_per_h, 3600.0 / 180.0, 1e-9);
}

}  // namespace
}  // namespace vsl::microsim
