// Simulated mornings: determinism, a hand-made incident gives a standing frontier while it
// lasts, option validation names the key.
#include "src/tse/day_simulator.h"

#include <gtest/gtest.h>

#include "src/io/config.h"
#include "src/tse/tse_config.h"
#include "src/util/input_error.h"

namespace vsl::tse {
namespace {

DayBase Base() {
  DayBase b;
  b.road.length_m = 10000.0;
  b.road.cells = 100;
  b.road.rho_max_veh_per_m = 0.32;
  b.road.speed_limit_mps = 30.0;
  b.road.upstream = model::UpstreamBoundary::kInflow;
  b.road.downstream = model::DownstreamBoundary::kOpen;
  b.demand.constant_veh_per_s = 1.5;
  b.duration_s = 1800.0;
  return b;
}

TEST(DaySimulator, DeterministicPerSeedAndDay) {
  const DayBase b = Base();
  DatasetOptions o;
  const DaySeries a = SimulateDay(b, o, 7, 3), c = SimulateDay(b, o, 7, 3);
  const DaySeries d = SimulateDay(b, o, 7, 4);
  EXPECT_EQ(a.speed_mps, c.speed_mps);
  EXPECT_NE(a.speed_mps, d.speed_mps);
  EXPECT_EQ(a.frames(25), 31u);  // 1800 s / 60 s + 1
  EXPECT_EQ(SegmentCentres(b).size(), 25u);
}

TEST(DaySimulator, IncidentFrontierStandsWhileItLasts) {
  const DayBase b = Base();
  DatasetOptions o;
  DayDraw draw;
  draw.initial_density_veh_per_m = 0.06;
  draw.incidents.push_back({70, 72, 300.0, 900.0, 4.0});  // 7000-7200 m, 5 to 15 min
  const DaySeries s = SimulateDraw(b, o, draw, 1, 0);
  const std::vector<double> x = SegmentCentres(b);
  auto heads = [&](int frame) {
    return FrontierVector(b.frontier, x.data(), s.speed_mps.data() + frame * 25, 25);
  };
  // While it lasts: one standing frontier on the incident's upstream side (segment 17,
  // 6800-7200 m) and a queue growing upstream behind it.
  for (int f = 8; f <= 14; ++f) {
    std::vector<uint8_t> want(25, 0);
    want[17] = 1;
    EXPECT_EQ(heads(f), want) << "frame " << f;
  }
  EXPECT_LT(s.speed_mps[14 * 25 + 12], s.speed_mps[8 * 25 + 12]);
  // Once cleared, the queue discharges (a rarefaction: no sharp frontier is left at 17).
  EXPECT_EQ(heads(22)[17], 0);
  // Without the incident the day is free flowing.
  const DaySeries free = SimulateDraw(b, o, DayDraw{1.0, 0.0, 1.0, 0.0, 0.06, {}, {}}, 1, 0);
  for (int f = 0; f < 31; ++f)
    EXPECT_EQ(FrontierVector(b.frontier, x.data(), free.speed_mps.data() + f * 25, 25),
              std::vector<uint8_t>(25, 0));
}

TEST(DaySimulator, EnvDaysAreSpreadEvenly) {
  int n = 0;
  for (int k = 0; k < 10; ++k) n += IsEnvDay(0.5, k) ? 1 : 0;
  EXPECT_EQ(n, 5);
  EXPECT_FALSE(IsEnvDay(0.0, 3));
  EXPECT_TRUE(IsEnvDay(1.0, 3));
  EXPECT_THROW(GenerateDataset(Base(), [] {
                 DatasetOptions o;
                 o.env_days_fraction = 0.5;
                 return o;
               }(), 1, 2, ""),
               InputError);
}

TEST(TseConfig, BadKeysAreNamedWithFileAndLine) {
  const io::Config c = io::Config::FromString(
      "[tse.data]\nseverity_min = 1.2\nseverity_max = 0.9\n[tse.fill]\nvanish = \"melt\"\n", "t.toml");
  try {
    ParseDatasetOptions(c.root().GetTable("tse"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("t.toml:3: key 'tse.data.severity_max'"), std::string::npos)
        << e.what();
  }
  try {
    ParseFillOptions(c.root().GetTable("tse"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tse.fill.vanish"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace vsl::tse
