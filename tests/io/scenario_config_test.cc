#include "src/io/scenario_config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "src/util/input_error.h"
#include "tests/util/error_of.h"

namespace vsl::io {
namespace {

using ::testing::HasSubstr;

const char kBase[] = R"([road]
length_m = 1000.0
cells = 10
rho_max_veh_per_m = 0.4
speed_limit_mps = 30.0
probes_m = [500.0]

[[road.zone]]
start_m = 600.0
end_m = 800.0
speed_limit_mps = 20.0
dynamic = true
onset_density_veh_per_m = 0.1
full_density_veh_per_m = 0.3
congested_speed_limit_mps = 8.0

[[road.zone]]
start_m = 100.0
end_m = 200.0
speed_limit_mps = 25.0

[initial]
density_veh_per_m = 0.1
[[initial.piece]]
start_m = 0.0
end_m = 300.0
density_veh_per_m = 0.3
[[initial.piece]]
start_m = 200.0
end_m = 400.0
density_veh_per_m = 0.05

[boundary]
upstream = "inflow"
inflow_veh_per_s = 0.5
downstream = "open"

[[av]]
position_m = 250.0
max_speed_mps = 9.0
alpha = 0.6

[[av]]
position_m = 0.0
max_speed_mps = 12.0
alpha = 0.3

[sim]
t_final_s = 60.0
cfl = 0.8
output_every_s = 2.5
threads = 3
)";

Scenario Parse(const std::string& text, const std::vector<std::string>& sets = {}) {
  Config c = Config::FromString(text, "s.toml", sets);
  Scenario s = ParseScenario(c.root());
  c.CheckAllKeysUsed();
  return s;
}

std::string ErrorOf(const std::string& text, const std::vector<std::string>& sets = {}) {
  return test::ErrorOf([&] { Parse(text, sets); });
}

// Replaces the first occurrence of `from` in kBase.
std::string Edit(const std::string& from, const std::string& to) {
  std::string s = kBase;
  const auto p = s.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  s.replace(p, from.size(), to);
  return s;
}

TEST(ScenarioConfigTest, ParsesEveryKey) {
  const Scenario s = Parse(kBase);
  EXPECT_EQ(s.road.length_m, 1000.0);
  EXPECT_EQ(s.road.cells, 10);
  EXPECT_EQ(s.road.rho_max_veh_per_m, 0.4);
  EXPECT_EQ(s.road.speed_limit_mps, 30.0);
  EXPECT_EQ(s.road.probes_m, std::vector<double>{500.0});
  ASSERT_EQ(s.road.zones.size(), 2u);
  EXPECT_EQ(s.road.zones[0].start_m, 600.0);
  EXPECT_EQ(s.road.zones[0].end_m, 800.0);
  EXPECT_EQ(s.road.zones[0].speed_limit_mps, 20.0);
  EXPECT_TRUE(s.road.zones[0].dynamic);
  EXPECT_EQ(s.road.zones[0].law.onset_density_veh_per_m, 0.1);
  EXPECT_EQ(s.road.zones[0].law.full_density_veh_per_m, 0.3);
  EXPECT_EQ(s.road.zones[0].law.congested_speed_limit_mps, 8.0);
  EXPECT_FALSE(s.road.zones[1].dynamic);
  EXPECT_EQ(s.road.upstream, model::UpstreamBoundary::kInflow);
  EXPECT_EQ(s.road.inflow_veh_per_s, 0.5);
  EXPECT_EQ(s.road.downstream, model::DownstreamBoundary::kOpen);
  EXPECT_EQ(s.road.cfl, 0.8);
  // Cell centres 50, 150, ...: pieces in order, the later one wins on [200, 300).
  EXPECT_EQ(s.initial_density,
            (std::vector<double>{0.3, 0.3, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1}));
  ASSERT_EQ(s.avs.size(), 2u);
  EXPECT_EQ(s.avs[0].position_m, 250.0);
  EXPECT_EQ(s.avs[0].max_speed_mps, 9.0);
  EXPECT_EQ(s.avs[0].alpha, 0.6);
  EXPECT_EQ(s.avs[0].id, 0);
  EXPECT_EQ(s.avs[1].id, 1);
  EXPECT_TRUE(s.avs[1].on_road);
  EXPECT_EQ(s.sim.t_final_s, 60.0);
  EXPECT_EQ(s.sim.output_every_s, 2.5);
  EXPECT_EQ(s.sim.threads, 3);
}

TEST(ScenarioConfigTest, DefaultsForOptionalKeys) {
  const Scenario s = Parse(R"([road]
length_m = 100.0
cells = 4
rho_max_veh_per_m = 0.2
speed_limit_mps = 10.0
[initial]
density_veh_per_m = 0.0
[sim]
t_final_s = 1.0
)");
  EXPECT_EQ(s.road.upstream, model::UpstreamBoundary::kFree);
  EXPECT_EQ(s.road.downstream, model::DownstreamBoundary::kFree);
  EXPECT_EQ(s.road.cfl, 0.9);
  EXPECT_EQ(s.sim.output_every_s, 1.0);
  EXPECT_EQ(s.sim.threads, 0);
  EXPECT_TRUE(s.avs.empty());
  EXPECT_TRUE(s.road.zones.empty());
  EXPECT_TRUE(s.road.probes_m.empty());
}

TEST(ScenarioConfigTest, OverridesApply) {
  const Scenario s = Parse(kBase, {"road.cells=20", "sim.cfl=0.5", "boundary.downstream=free"});
  EXPECT_EQ(s.road.cells, 20);
  EXPECT_EQ(s.initial_density.size(), 20u);
  EXPECT_EQ(s.road.cfl, 0.5);
  EXPECT_EQ(s.road.downstream, model::DownstreamBoundary::kFree);
}

TEST(ScenarioConfigTest, UnknownKeyIsCaughtByCheckAllKeysUsed) {
  const std::string msg = ErrorOf(Edit("cfl = 0.8", "cfl = 0.8\ncfll = 1"));
  EXPECT_THAT(msg, HasSubstr("s.toml:51: key 'sim.cfll': unknown key"));
}

TEST(ScenarioConfigTest, MissingKeysAndTables) {
  EXPECT_THAT(ErrorOf(Edit("cells = 10\n", "")), HasSubstr("key 'road.cells': missing"));
  EXPECT_THAT(ErrorOf(Edit("t_final_s = 60.0\n", "")), HasSubstr("key 'sim.t_final_s': missing"));
  EXPECT_THAT(ErrorOf(Edit("[sim]", "[simulation]")), HasSubstr("missing required table [sim]"));
  EXPECT_THAT(ErrorOf(Edit("position_m = 250.0\n", "")),
              HasSubstr("key 'av[0].position_m': missing"));
  EXPECT_THAT(ErrorOf(Edit("inflow_veh_per_s = 0.5\n", "")),
              HasSubstr("key 'boundary.inflow_veh_per_s': missing"));
  EXPECT_THAT(ErrorOf(Edit("onset_density_veh_per_m = 0.1\n", "")),
              HasSubstr("key 'road.zone[0].onset_density_veh_per_m': missing"));
  EXPECT_THAT(ErrorOf(Edit("density_veh_per_m = 0.05\n", "")),
              HasSubstr("key 'initial.piece[1].density_veh_per_m': missing"));
}

TEST(ScenarioConfigTest, WrongTypes) {
  EXPECT_THAT(ErrorOf(Edit("cells = 10", "cells = 10.0")),
              HasSubstr("s.toml:3: key 'road.cells': expected an integer, got float"));
  EXPECT_THAT(ErrorOf(Edit("dynamic = true", "dynamic = \"yes\"")),
              HasSubstr("s.toml:12: key 'road.zone[0].dynamic': expected true or false"));
  EXPECT_THAT(ErrorOf(Edit("upstream = \"inflow\"", "upstream = 1")),
              HasSubstr("key 'boundary.upstream': expected a string"));
  EXPECT_THAT(ErrorOf(kBase, {"av=3"}), HasSubstr("--set: key 'av': expected an array of tables"));
  EXPECT_THAT(ErrorOf(Edit("length_m = 1000.0", "length_m = \"1 km\"")),
              HasSubstr("s.toml:2: key 'road.length_m': expected a number, got string"));
}

TEST(ScenarioConfigTest, UnknownEnumStrings) {
  EXPECT_THAT(ErrorOf(Edit("upstream = \"inflow\"", "upstream = \"demand\"")),
              HasSubstr("s.toml:34: key 'boundary.upstream': unknown value \"demand\""));
  EXPECT_THAT(ErrorOf(Edit("downstream = \"open\"", "downstream = \"closed\"")),
              HasSubstr("s.toml:36: key 'boundary.downstream': unknown value \"closed\""));
}

struct RangeCase {
  const char* from;
  const char* to;
  const char* expect;  // substring of the message, incl. line
};

class ScenarioRangeTest : public ::testing::TestWithParam<RangeCase> {};

TEST_P(ScenarioRangeTest, RejectsWithKeyAndLine) {
  const RangeCase& c = GetParam();
  EXPECT_THAT(ErrorOf(Edit(c.from, c.to)), HasSubstr(c.expect));
}

INSTANTIATE_TEST_SUITE_P(
    AllCases, ScenarioRangeTest,
    ::testing::Values(
        RangeCase{"cells = 10", "cells = 1", "s.toml:3: key 'road.cells': value 1 out of range"},
        RangeCase{"length_m = 1000.0", "length_m = 0.0", "s.toml:2: key 'road.length_m'"},
        RangeCase{"rho_max_veh_per_m = 0.4", "rho_max_veh_per_m = -1",
                  "s.toml:4: key 'road.rho_max_veh_per_m'"},
        RangeCase{"speed_limit_mps = 30.0", "speed_limit_mps = 0",
                  "s.toml:5: key 'road.speed_limit_mps'"},
        RangeCase{"probes_m = [500.0]", "probes_m = [500.0, 1001.0]",
                  "s.toml:6: key 'road.probes_m': element 1 = 1001 outside the road"},
        RangeCase{"cfl = 0.8", "cfl = 1.5", "s.toml:50: key 'sim.cfl': value 1.5 out of range"},
        RangeCase{"cfl = 0.8", "cfl = 0.0", "s.toml:50: key 'sim.cfl'"},
        RangeCase{"alpha = 0.6", "alpha = 1.0", "s.toml:41: key 'av[0].alpha': value 1"},
        RangeCase{"alpha = 0.3", "alpha = 0.0", "s.toml:46: key 'av[1].alpha': value 0"},
        RangeCase{"\ndensity_veh_per_m = 0.1", "\ndensity_veh_per_m = 0.5",
                  "s.toml:23: key 'initial.density_veh_per_m': value 0.5 out of range [0, 0.4]"},
        RangeCase{"\ndensity_veh_per_m = 0.3", "\ndensity_veh_per_m = -0.1",
                  "s.toml:27: key 'initial.piece[0].density_veh_per_m'"},
        RangeCase{"end_m = 300.0", "end_m = 1300.0", "s.toml:26: key 'initial.piece[0].end_m'"},
        RangeCase{"start_m = 600.0", "start_m = -1.0", "s.toml:9: key 'road.zone[0].start_m'"},
        RangeCase{"end_m = 800.0", "end_m = 1200.0", "s.toml:10: key 'road.zone[0].end_m'"},
        RangeCase{"end_m = 800.0", "end_m = 600.0",
                  "s.toml:10: key 'road.zone[0].end_m': value 600 must be greater than start_m"},
        RangeCase{"speed_limit_mps = 20.0", "speed_limit_mps = -20.0",
                  "s.toml:11: key 'road.zone[0].speed_limit_mps'"},
        RangeCase{"full_density_veh_per_m = 0.3", "full_density_veh_per_m = 0.05",
                  "s.toml:14: key 'road.zone[0].full_density_veh_per_m': value 0.05 must be"},
        RangeCase{"full_density_veh_per_m = 0.3", "full_density_veh_per_m = 0.5",
                  "s.toml:14: key 'road.zone[0].full_density_veh_per_m'"},
        RangeCase{"congested_speed_limit_mps = 8.0", "congested_speed_limit_mps = 25.0",
                  "s.toml:15: key 'road.zone[0].congested_speed_limit_mps'"},
        RangeCase{"speed_limit_mps = 25.0",
                  "speed_limit_mps = 25.0\ndynamic = false\n"
                  "onset_density_veh_per_m = 0.1",
                  "s.toml:22: key 'road.zone[1].onset_density_veh_per_m': only allowed in a "
                  "dynamic zone"},
        RangeCase{"position_m = 250.0", "position_m = 1000.0",
                  "s.toml:39: key 'av[0].position_m': value 1000 outside the road"},
        RangeCase{"position_m = 0.0", "position_m = -5.0", "s.toml:44: key 'av[1].position_m'"},
        RangeCase{"max_speed_mps = 9.0", "max_speed_mps = 0.0",
                  "s.toml:40: key 'av[0].max_speed_mps'"},
        RangeCase{"output_every_s = 2.5", "output_every_s = 0.0",
                  "s.toml:51: key 'sim.output_every_s': value 0 must be > 0"},
        RangeCase{"output_every_s = 2.5", "output_every_s = -1",
                  "s.toml:51: key 'sim.output_every_s'"},
        RangeCase{"t_final_s = 60.0", "t_final_s = 0.0", "s.toml:49: key 'sim.t_final_s'"},
        RangeCase{"threads = 3", "threads = -1", "s.toml:52: key 'sim.threads'"},
        RangeCase{"inflow_veh_per_s = 0.5", "inflow_veh_per_s = -0.5",
                  "s.toml:35: key 'boundary.inflow_veh_per_s'"}));

// The tabulated zone law (issue 25) in place of zone[0]'s piecewise-linear keys (lines 13-15).
std::string TableZone(const std::string& keys) {
  return Edit(
      "onset_density_veh_per_m = 0.1\nfull_density_veh_per_m = 0.3\ncongested_speed_limit_mps = "
      "8.0",
      keys);
}

TEST(ScenarioConfigTest, TabulatedZoneLaw) {
  const Scenario s = Parse(
      TableZone("table_density_veh_per_m = [0.0, 0.1, 0.3]\ntable_speed_mps = [18.0, 10.0, 4.0]"));
  const model::DynamicZoneLaw& law = s.road.zones[0].law;
  ASSERT_TRUE(law.tabulated());
  EXPECT_EQ(law.table_density_veh_per_m, (std::vector<double>{0.0, 0.1, 0.3}));
  EXPECT_EQ(law.table_speed_mps, (std::vector<double>{18.0, 10.0, 4.0}));
  const std::string k = "table_density_veh_per_m = [0.0, 0.1, 0.3]\n";
  for (const auto& [keys, expect] : std::vector<std::pair<std::string, std::string>>{
           {"table_density_veh_per_m = [0.1]\ntable_speed_mps = [4.0]",
            "s.toml:13: key 'road.zone[0].table_density_veh_per_m': has 1 point(s)"},
           {k + "table_speed_mps = [18.0, 10.0]",
            "s.toml:14: key 'road.zone[0].table_speed_mps': has 2 points"},
           {"table_density_veh_per_m = [0.0, 0.2, 0.2]\ntable_speed_mps = [18.0, 10.0, 4.0]",
            "s.toml:13: key 'road.zone[0].table_density_veh_per_m': element 2 = 0.2 must be "
            "greater than element 1"},
           {"table_density_veh_per_m = [0.0, 0.1, 0.5]\ntable_speed_mps = [18.0, 10.0, 4.0]",
            "s.toml:13: key 'road.zone[0].table_density_veh_per_m': element 2 = 0.5 outside [0, "
            "road.rho_max_veh_per_m = 0.4]"},
           {k + "table_speed_mps = [25.0, 10.0, 4.0]",
            "s.toml:14: key 'road.zone[0].table_speed_mps': element 0 = 25 out of range (0, 20]"},
           {k + "table_speed_mps = [18.0, 10.0, 0.0]",
            "s.toml:14: key 'road.zone[0].table_speed_mps': element 2 = 0 out of range"},
           {k + "table_speed_mps = [18.0, 10.0, 4.0]\nonset_density_veh_per_m = 0.1",
            "s.toml:15: key 'road.zone[0].onset_density_veh_per_m': not allowed beside"},
           {"table_speed_mps = [18.0, 10.0, 4.0]",
            "key 'road.zone[0].table_density_veh_per_m': missing"}})
    EXPECT_THAT(ErrorOf(TableZone(keys)), HasSubstr(expect)) << keys;
  EXPECT_THAT(ErrorOf(Edit("speed_limit_mps = 25.0",
                           "speed_limit_mps = 25.0\ntable_speed_mps = [1.0, 2.0]")),
              HasSubstr("s.toml:21: key 'road.zone[1].table_speed_mps': only allowed in a "
                        "dynamic zone"));
}

TEST(ScenarioConfigTest, RangeErrorFromOverrideSaysSet) {
  EXPECT_THAT(ErrorOf(kBase, {"sim.cfl=2"}), HasSubstr("--set: key 'sim.cfl': value 2"));
}

TEST(ScenarioConfigTest, OutputTimesEndExactlyAtTFinal) {
  SimOptions o;
  o.t_final_s = 10.0;
  o.output_every_s = 2.5;
  EXPECT_EQ(OutputTimes(o), (std::vector<double>{0.0, 2.5, 5.0, 7.5, 10.0}));
  o.t_final_s = 6.0;
  EXPECT_EQ(OutputTimes(o), (std::vector<double>{0.0, 2.5, 5.0, 6.0}));
  o.t_final_s = 1.0;
  o.output_every_s = 0.1;  // 10 * 0.1 != 1.0 in floating point; still 11 frames
  const auto t = OutputTimes(o);
  ASSERT_EQ(t.size(), 11u);
  EXPECT_EQ(t.back(), 1.0);
  o.output_every_s = 5.0;  // longer than the run: just 0 and t_final
  EXPECT_EQ(OutputTimes(o), (std::vector<double>{0.0, 1.0}));
}

TEST(ScenarioConfigTest, PiecesAreReusableForEnvironments) {
  // The RL environment parses [road] and [boundary] without [initial]/[sim].
  Config c = Config::FromString(kBase, "s.toml");
  model::RoadSpec spec = ParseRoad(RequireTable(c.root(), "road"));
  ConfigTable b = RequireTable(c.root(), "boundary");
  ParseBoundary(&b, spec);
  EXPECT_EQ(spec.zones.size(), 2u);
  EXPECT_EQ(spec.upstream, model::UpstreamBoundary::kInflow);
  EXPECT_NO_THROW(spec.Validate());
}

}  // namespace
}  // namespace vsl::io
