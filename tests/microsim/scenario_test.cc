// ParseMicrosimOptions through its key lists (scenario.cc, src/io/config_fields.h): each
// table's keys are read, a bad value is refused naming file, line and key in the wording
// of the hand-written parser it replaced (bounds, types, names of a closed set, fixed-size
// arrays, sub-tables), every key read is marked used, and the values land in their fields.
#include "src/microsim/scenario.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "src/io/config.h"
#include "tests/util/error_of.h"

namespace vsl::microsim {
namespace {

using ::vsl::test::ErrorOf;

std::string ParseError(const std::string& text) {
  return ErrorOf([&] {
    const io::Config c = io::Config::FromString(text, "m.toml");
    ParseMicrosimOptions(c);
    c.CheckAllKeysUsed();
  });
}

TEST(ParseMicrosimOptions, ErrorMessagesNameFileLineAndKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[corridor]\nlanes = 9\n", "m.toml:2: key 'corridor.lanes': value 9 out of range [1, 8]"},
      {"[corridor]\nlength_m = \"long\"\n",
       "m.toml:2: key 'corridor.length_m': expected a number, got string"},
      {"[sim]\nstep_length_s = 5.0\n",
       "m.toml:2: key 'sim.step_length_s': sim.step_length_s = 5: must be in [0.01, 2]"},
      {"[sim]\nballistic = 1\n",
       "m.toml:2: key 'sim.ballistic': expected true or false, got integer"},
      {"[zone]\nend_m = 1e9\n",
       "m.toml:2: key 'zone.end_m': zone.end_m = 1000000000: must lie inside the corridor (< "
       "corridor.length_m = 11000)"},
      {"[zone]\nlaw = \"cubic\"\n",
       "m.toml:2: key 'zone.law': expected \"piecewise_linear\" or \"idm_equilibrium\", got "
       "\"cubic\""},
      {"[demand]\narrivals = \"burst\"\n",
       "m.toml:2: key 'demand.arrivals': expected \"poisson\" or \"uniform\", got \"burst\""},
      {"[demand]\nmode = \"convoy\"\n",
       "m.toml:2: key 'demand.mode': expected \"flow\" or \"platoon\", got \"convoy\""},
      {"[demand]\nplatoon_vehicles = 0\n",
       "m.toml:2: key 'demand.platoon_vehicles': value 0 out of range [1, 1e+06]"},
      {"[demand]\ntimes_s = 3\n",
       "m.toml:2: key 'demand.times_s': expected an array of numbers, got integer"},
      {"[human]\ntau_s = \"slow\"\n", "m.toml:2: key 'human.tau_s': expected a number, got string"},
      {"[av]\ntau_by_gap_s = [1.0, 2.0]\n",
       "m.toml:2: key 'av.tau_by_gap_s': needs 3 values (ACC gap settings 0, 1, 2), got 2"},
      {"[human_noise]\nmodel = \"wiener\"\n",
       "m.toml:2: key 'human_noise.model': expected \"none\", \"eidm\", \"krauss\" or \"accel\", "
       "got \"wiener\""},
      {"[human_noise]\naction_step_s = 0.7\n",
       "m.toml:2: key 'human_noise.action_step_s': human_noise.action_step_s = 0.7: must be a "
       "multiple of sim.step_length_s = 0.5"},
      {"[av_controller]\nmode = \"pid\"\n",
       "m.toml:2: key 'av_controller.mode': expected \"cap\", \"follower_stopper\" or "
       "\"gap_opener\", got \"pid\""},
      {"[av_controller]\nband_decels_mps2 = [1.0]\n",
       "m.toml:2: key 'av_controller.band_decels_mps2': needs 3 values (bands 1, 2, 3), got 1"},
      {"[av_controller.gap_opener]\nreference = \"max\"\n",
       "m.toml:2: key 'av_controller.gap_opener.reference': expected \"mean\" or \"braking\", got "
       "\"max\""},
      {"[av_controller.gap_opener]\nstandstill_gaps_m = [1.0, 2.0]\n",
       "m.toml:2: key 'av_controller.gap_opener.standstill_gaps_m': needs 3 values (bands 1, 2, "
       "3), got 2"},
      {"[ramps]\nenabled = true\non_flow_veh_per_h = [1.0, 2.0]\n",
       "m.toml:3: key 'ramps.on_flow_veh_per_h': ramps.on_flow_veh_per_h: needs one value or one "
       "per demand.times_s knot (6), got 2"},
      {"[observation]\ninterval_s = 0.7\n",
       "m.toml:1: key 'observation.latency_s': observation.latency_s = 180: must be a multiple of "
       "interval_s = 0.7 (snapshots are whole intervals)"},
      {"[output]\ncongested_window_s = [1.0]\n",
       "m.toml:2: key 'output.congested_window_s': needs [start, end] (s), got 1 values"},
      {"[output]\nenergy_model = \"diesel\"\n",
       "m.toml:2: key 'output.energy_model': expected \"hbefa3\" or \"pfm2019rav4\", got "
       "\"diesel\""},
      {"[zone]\nlength_m = 1.0\n", "m.toml:2: key 'zone.length_m': unknown key"},
      {"[av_controller.gap_opener]\nbogus = 1\n",
       "m.toml:2: key 'av_controller.gap_opener.bogus': unknown key"},
  };
  for (const auto& [text, want] : cases) EXPECT_EQ(ParseError(text), want) << text;
}

TEST(ParseMicrosimOptions, ReadsEveryKindOfField) {
  const io::Config c = io::Config::FromString(
      "[corridor]\nlanes = 3\nspeed_limit_mps = 25.0\n"
      "[sim]\nballistic = false\n"
      "[zone]\nlaw = \"idm_equilibrium\"\n"
      "[demand]\narrivals = \"uniform\"\nmode = \"platoon\"\nplatoon_vehicles = 40\n"
      "[human]\nemission_class = \"HBEFA3/PC_D_EU4\"\ntau_s = 1.4\n"
      "[av]\ntau_by_gap_s = [1.0, 1.5, 2.5]\n"
      "[human_noise]\nmodel = \"krauss\"\n"
      "[av_controller]\nmode = \"gap_opener\"\n"
      "[av_controller.gap_opener]\nreference = \"braking\"\nstandstill_gaps_m = [3.0, 4.0, 5.0]\n"
      "[output]\ncongested_window_s = [100.0, 200.0]\nenergy_model = \"pfm2019rav4\"\n",
      "m.toml");
  const MicrosimOptions o = ParseMicrosimOptions(c);
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
  EXPECT_EQ(o.lanes, 3);
  EXPECT_FALSE(o.ballistic);
  EXPECT_EQ(o.zone.kind, ZoneLawKind::kIdmEquilibrium);
  EXPECT_EQ(o.zone.speed_limit_mps, 25.0);    // derived from the corridor
  EXPECT_EQ(o.zone.idm.time_headway_s, 1.4);  // derived from [human]
  EXPECT_FALSE(o.demand.poisson);
  EXPECT_TRUE(o.demand.platoon);
  EXPECT_EQ(o.demand.platoon_vehicles, 40);
  EXPECT_EQ(o.human.emission_class, "HBEFA3/PC_D_EU4");
  EXPECT_EQ(o.av.tau_by_gap_s[2], 2.5);
  EXPECT_EQ(o.human_noise.model, HumanNoiseModel::kKrauss);
  EXPECT_EQ(o.av_controller.mode, AvControlMode::kGapOpener);
  EXPECT_EQ(o.av_controller.gap_opener.reference, GapOpenerReferenceMode::kBraking);
  EXPECT_EQ(o.av_controller.gap_opener.standstill_gaps_m[1], 4.0);
  EXPECT_EQ(o.output.congested_window_s[1], 200.0);
  EXPECT_EQ(o.output.energy_model, EnergyModel::kPfm2019Rav4);
}

TEST(ParseMicrosimOptions, AbsentTablesKeepTheDefaults) {
  const io::Config c = io::Config::FromString("", "m.toml");
  const MicrosimOptions o = ParseMicrosimOptions(c);
  const MicrosimOptions d;
  EXPECT_EQ(o.length_m, d.length_m);
  EXPECT_EQ(o.lanes, d.lanes);
  EXPECT_EQ(o.demand.flow_veh_per_h, d.demand.flow_veh_per_h);
  EXPECT_EQ(o.av_controller.gap_opener.reference_lookahead_m,
            d.av_controller.gap_opener.reference_lookahead_m);
  EXPECT_EQ(o.zone.speed_limit_mps, d.speed_limit_mps);
}

}  // namespace
}  // namespace vsl::microsim
