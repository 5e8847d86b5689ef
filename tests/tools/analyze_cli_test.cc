// `vsl analyze` through the binary: the default corridor is controllable, the paper's
// alpha = 0.6 on it is not (an answer, exit 0), bad input exits 2 naming the key.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "tests/tools/cli_test_util.h"

namespace vsl {
namespace {

using ::testing::HasSubstr;
using testing::RunVsl;

const std::string kDefault = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";
const std::string kMicrosimDir = std::string(VSL_SOURCE_DIR) + "/configs";

// The value of `key=` on its own line of out ("" when absent).
std::string Value(const std::string& out, const std::string& key) {
  const std::string k = "\n" + key + "=";
  const size_t a = ("\n" + out).find(k);
  if (a == std::string::npos) return "";
  const size_t b = a + k.size() - 1;
  return out.substr(b, out.find('\n', b) - b);
}

// Writes src's text to dst with the first `from` replaced by `to` (a bad value in the file,
// so that the error can name its line).
void WriteEdited(const std::string& src, const std::string& from, const std::string& to,
                 const std::string& dst) {
  std::string text = vsl::testing::Slurp(src);
  const size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos) << from << " not in " << src;
  text.replace(at, from.size(), to);
  std::ofstream(dst) << text;
}

TEST(AnalyzeCli, DefaultCorridorIsControllable) {
  const auto r = RunVsl({"analyze", "--config", kDefault});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(Value(r.output, "controllable"), "1");
  EXPECT_EQ(Value(r.output, "meter_ceiling_veh_per_s"), "1.8");
  EXPECT_EQ(Value(r.output, "dropped_discharge_veh_per_s"), "1.44");
  EXPECT_NEAR(std::stod(Value(r.output, "metered_capacity_veh_per_s")), 1.633, 0.001);
  EXPECT_GT(std::stod(Value(r.output, "throughput_gain_bound_pct")), 3.0);
  EXPECT_GT(std::stod(Value(r.output, "excess_volume_veh")), 0.0);
  EXPECT_THAT(r.output, HasSubstr("meter_speed_mps=0 meter_flow_veh_per_s=1.8\n"));
  EXPECT_EQ(Value(r.output, "reason"), "");
}

TEST(AnalyzeCli, UncontrollableCorridorIsAnAnswerNotAnError) {
  const auto r = RunVsl({"analyze", "--config", kDefault, "--set", "av.alpha=0.6"});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(Value(r.output, "controllable"), "0");
  EXPECT_EQ(Value(r.output, "rate_gain_bound_veh_per_s"), "0");
  EXPECT_THAT(Value(r.output, "reason"), HasSubstr("meter ceiling"));
}

TEST(AnalyzeCli, BadInputExitsTwoNamingTheKey) {
  struct Case {
    std::string set, key;
  };
  for (const Case& c : {Case{"av.alpha=1.5", "av.alpha"},
                        Case{"buffer.release_margin=1.0", "buffer.release_margin"},
                        Case{"buffer.mode=\"sometimes\"", "buffer.mode"},
                        Case{"road.no_such_key=1", "road.no_such_key"}}) {
    const auto r = RunVsl({"analyze", "--config", kDefault, "--set", c.set});
    EXPECT_EQ(r.code, 2) << c.set << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr(c.key)) << c.set;
  }
  const auto missing = RunVsl({"analyze", "--config", "/nonexistent/x.toml"});
  EXPECT_EQ(missing.code, 2) << missing.output;
  EXPECT_THAT(missing.output, HasSubstr("/nonexistent/x.toml"));
}

// The one-lane config (issue 16): the car-following AV law, whose meter rises with the AV's
// speed, and the small bound the 7% drop of the fitted zone leaves.
TEST(AnalyzeCli, OneLaneConfigUsesTheCarFollowingLaw) {
  const std::string cfg = std::string(VSL_SOURCE_DIR) + "/configs/onelane.toml";
  const auto r = RunVsl({"analyze", "--config", cfg});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(Value(r.output, "av_law"), "car_following");
  EXPECT_EQ(Value(r.output, "alpha"), "");
  EXPECT_EQ(Value(r.output, "controllable"), "1");
  EXPECT_THAT(r.output, HasSubstr("meter_speed_mps=0 meter_flow_veh_per_s=0\n"));
  // q_cf(5) = 5 / (7.78199 + 5 * 1.1108) on the meter table.
  EXPECT_NEAR(
      std::stod(r.output.substr(r.output.find("meter_speed_mps=5 meter_flow_veh_per_s=") + 39)),
      5.0 / (7.78199 + 5.0 * 1.1108), 1e-5);
  // The release speed: the platoon behind an AV at w flows at 0.95 q_cap.
  const double q_t = std::stod(Value(r.output, "meter_target_veh_per_s"));
  EXPECT_NEAR(std::stod(Value(r.output, "best_meter_speed_mps")),
              q_t * 7.78199 / (1.0 - q_t * 1.1108), 1e-4);
  const double bound = std::stod(Value(r.output, "throughput_gain_bound_pct"));
  EXPECT_GT(bound, 0.0);
  EXPECT_LT(bound, 5.0);  // below the paper's +5%: the README says why
  EXPECT_GT(std::stod(Value(r.output, "meter_ceiling_speed_mps")), 5.0);
}

TEST(AnalyzeCli, OneLaneBadLawKeysExitTwoNamingFileKeyAndLine) {
  const std::string cfg = std::string(VSL_SOURCE_DIR) + "/configs/onelane.toml";
  struct Case {
    std::string set, key;
  };
  for (const Case& c :
       {Case{"av.law=\"sideways\"", "av.law"}, Case{"av.jam_spacing_m=0", "av.jam_spacing_m"},
        Case{"av.time_headway_s=-1", "av.time_headway_s"},
        Case{"buffer.switch_on_s=-1", "buffer.switch_on_s"},
        Case{"buffer.release_before_m=-1", "buffer.release_before_m"},
        Case{"buffer.av_law=\"car_following\"", "buffer.av_law"}}) {
    const auto r = RunVsl({"analyze", "--config", cfg, "--set", c.set});
    EXPECT_EQ(r.code, 2) << c.set << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr("key '" + c.key + "'")) << c.set;
  }
  // In the file: its name and the line.
  const std::string bad = ::testing::TempDir() + "/onelane_bad_law.toml";
  WriteEdited(cfg, "law = \"car_following\"", "law = \"sideways\"", bad);
  const auto r = RunVsl({"analyze", "--config", bad});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("onelane_bad_law.toml:"));
  EXPECT_THAT(r.output, HasSubstr("key 'av.law'"));
}

// ---------------------------------------------------------------------------------------
// A `vsl microsim` config: the bound in SUMO's terms (issue 16), counted on the mainline
// downstream of the zone, where the microsim counts its throughput.

const std::string kMicrosim4 = std::string(VSL_SOURCE_DIR) + "/configs/microsim_4lane.toml";

// The four-lane weave: 90% of the metered mainline passes the zone's end and the 600 veh/h
// on-ramp joins unmetered. Its measured drop (3.9%) is smaller than the design's 5% margin,
// so with the shipped margin no buffer can gain; at margin 0 the point-queue bound is small.
TEST(AnalyzeCli, FourLaneMicrosimConfigCountsTheWeave) {
  const auto r = RunVsl({"analyze", "--config", kMicrosim4});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(Value(r.output, "scenario"), "microsim");
  EXPECT_EQ(Value(r.output, "lanes"), "4");
  EXPECT_EQ(Value(r.output, "av_law"), "alpha");
  EXPECT_EQ(Value(r.output, "through_share"), "0.9");
  EXPECT_NEAR(std::stod(Value(r.output, "joining_veh_per_s")), 600.0 / 3600.0, 1e-6);
  const double q_cap = std::stod(Value(r.output, "metered_capacity_veh_per_s"));
  const double q_drop = std::stod(Value(r.output, "dropped_discharge_veh_per_s"));
  EXPECT_NEAR(q_cap, 1.46934, 1e-6);
  EXPECT_NEAR(q_drop, 1.41244, 1e-6);
  EXPECT_EQ(Value(r.output, "controllable"), "0");
  EXPECT_EQ(Value(r.output, "rate_gain_bound_veh_per_s"), "0");
  EXPECT_THAT(Value(r.output, "reason"), HasSubstr("meter target (1 - margin) q_cap"));
  // The nominal peak at the zone's end: 0.9 x 6408 + 600 veh/h.
  EXPECT_NEAR(std::stod(Value(r.output, "peak_demand_veh_per_s")), (0.9 * 6408 + 600) / 3600.0,
              1e-4);
  // Meter table: the bottleneck gets 0.9 q + 1/6 of each meter flow.
  const std::string row = "meter_speed_mps=5 meter_flow_veh_per_s=";
  const size_t at = r.output.find(row);
  ASSERT_NE(at, std::string::npos) << r.output;
  const double q5 = std::stod(r.output.substr(at + row.size()));
  const std::string b = "at_bottleneck_veh_per_s=";
  const double b5 = std::stod(r.output.substr(r.output.find(b, at) + b.size()));
  EXPECT_NEAR(b5, 0.9 * q5 + 600.0 / 3600.0, 1e-5);
  // The planner's design meters (1 - margin) q_cap on the mainline: at the bottleneck
  // 0.9 x 0.95 q_cap + 1/6.
  EXPECT_NEAR(std::stod(Value(r.output, "design_at_bottleneck_veh_per_s")),
              0.9 * 0.95 * q_cap + 600.0 / 3600.0, 1e-5);

  const auto z = RunVsl({"analyze", "--config", kMicrosim4, "--set", "buffer.release_margin=0"});
  ASSERT_EQ(z.code, 0) << z.output;
  EXPECT_EQ(Value(z.output, "controllable"), "1");
  EXPECT_NEAR(std::stod(Value(z.output, "rate_gain_bound_pct")), 100.0 * (q_cap / q_drop - 1.0),
              0.01);
  const double bound = std::stod(Value(z.output, "throughput_gain_bound_pct"));
  EXPECT_GT(bound, 0.0);
  EXPECT_LT(bound, 100.0 * (q_cap / q_drop - 1.0));
}

// One lane: the microsim config and the calibrated PDE config (configs/onelane.toml, fitted
// to the same runs) give the same bound.
TEST(AnalyzeCli, OneLaneMicrosimConfigMatchesTheCalibratedPdeConfig) {
  const auto m = RunVsl({"analyze", "--config", kMicrosimDir + "/microsim.toml"});
  const auto p = RunVsl({"analyze", "--config", kMicrosimDir + "/onelane.toml"});
  ASSERT_EQ(m.code, 0) << m.output;
  ASSERT_EQ(p.code, 0) << p.output;
  EXPECT_EQ(Value(m.output, "through_share"), "1");
  EXPECT_EQ(Value(m.output, "joining_veh_per_s"), "0");
  EXPECT_EQ(Value(m.output, "av_law"), "car_following");
  for (const char* key : {"rate_gain_bound_pct", "throughput_gain_bound_pct", "controllable"})
    EXPECT_EQ(Value(m.output, key), Value(p.output, key)) << key;
}

TEST(AnalyzeCli, OneLaneMicrosimConfigReportsThatAPlatoonLocksTheZone) {
  // The shipped zone law: a platoon at the fitted car-following spacing (7.78 m + 1.11 s x
  // 30 m/s) fills the lane at 0.0243 veh/m, above the 0.0075 onset, and slows to the
  // congested 8 m/s: no platoon meter gains there (zone_law.h PlatoonSpeed).
  const auto m = RunVsl({"analyze", "--config", kMicrosimDir + "/microsim.toml"});
  ASSERT_EQ(m.code, 0) << m.output;
  EXPECT_EQ(Value(m.output, "zone_platoon_density_at_limit_veh_per_m"), "0.0243274");
  EXPECT_EQ(Value(m.output, "zone_platoon_speed_mps"), "8");
  EXPECT_EQ(Value(m.output, "zone_platoon_locks"), "1");
  EXPECT_EQ(Value(m.output, "platoon_throughput_bound_pct"), "0");
  // A zone whose onset lies above that density keeps a platoon at the limit: no lock, and
  // no platoon bound printed.
  const auto g =
      RunVsl({"analyze", "--config", kMicrosimDir + "/microsim.toml", "--set",
              "zone.onset_density_veh_per_m=0.03", "--set", "zone.full_density_veh_per_m=0.05"});
  ASSERT_EQ(g.code, 0) << g.output;
  EXPECT_EQ(Value(g.output, "zone_platoon_speed_mps"), "30");
  EXPECT_EQ(Value(g.output, "zone_platoon_locks"), "0");
  EXPECT_THAT(g.output, ::testing::Not(HasSubstr("platoon_throughput_bound_pct")));
  // Four lanes (the alpha law: traffic passes the AVs): no platoon lines.
  const auto f = RunVsl({"analyze", "--config", kMicrosim4});
  ASSERT_EQ(f.code, 0) << f.output;
  EXPECT_THAT(f.output, ::testing::Not(HasSubstr("zone_platoon")));
}

TEST(AnalyzeCli, PaperConfigAnalysesTheAuthorsZoneLaw) {
  // configs/microsim_paper.toml (issue 25): V_BN = 0.6 v_e(k), the authors' IDM.
  const std::string paper = kMicrosimDir + "/microsim_paper.toml";
  const auto r = RunVsl({"analyze", "--config", paper});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(Value(r.output, "zone_law"), "idm_equilibrium");
  EXPECT_NEAR(std::stod(Value(r.output, "zone_flux_peak_veh_per_h")), 1563.3, 0.1);
  EXPECT_NEAR(std::stod(Value(r.output, "zone_flux_peak_density_veh_per_km")), 37.37, 0.02);
  EXPECT_NEAR(std::stod(Value(r.output, "zone_flux_at_50_veh_per_km_veh_per_h")), 1485.7, 0.1);
  EXPECT_EQ(Value(r.output, "zone_jam_density_veh_per_km"), "166.667");
  EXPECT_THAT(r.output, HasSubstr("zone_density_veh_per_km=0 zone_limit_mps=19.8 "));
  // The free state with the braking lag carries more than the static peak.
  EXPECT_GT(std::stod(Value(r.output, "zone_free_capacity_veh_per_h")), 1563.3);
  // The shipped demand (1492 veh/h) keeps the zone free: no buffer can pass more.
  EXPECT_EQ(Value(r.output, "zone_none_state"), "free");
  EXPECT_EQ(Value(r.output, "zone_buffer_bound_pct"), "0");
  EXPECT_EQ(Value(r.output, "throughput_gain_bound_pct"), "0");
  // A compact AV platoon (6 m + v x 1 s) is past the peak: it locks the zone.
  EXPECT_EQ(Value(r.output, "zone_platoon_locks"), "1");
  EXPECT_THAT(r.output, ::testing::Not(HasSubstr("zone_onset_density")));
  // The authors' closed platoon (about 2770 veh/h) is above the free capacity: none collapses
  // to the measured discharge, and a meter that keeps the zone free would gain.
  const auto p = RunVsl({"analyze", "--config", paper, "--set", "demand.mode=platoon", "--set",
                         "demand.platoon_speed_mps=20", "--set", "demand.platoon_time_gap_s=1.1"});
  ASSERT_EQ(p.code, 0) << p.output;
  EXPECT_EQ(Value(p.output, "zone_none_state"), "collapses");
  EXPECT_GT(std::stod(Value(p.output, "zone_buffer_bound_pct")), 100.0);
  // Bad values of the law's keys: exit 2, the key named, nothing printed.
  for (const std::string set :
       {"zone.coefficient=1.5", "zone.forced_decel_mps2=0", "zone.law=idm", "demand.mode=closed"}) {
    const auto b = RunVsl({"analyze", "--config", paper, "--set", set});
    EXPECT_EQ(b.code, 2) << set << ": " << b.output;
    EXPECT_THAT(b.output, HasSubstr("key '" + set.substr(0, set.find('=')) + "'")) << b.output;
    EXPECT_THAT(b.output, ::testing::Not(HasSubstr("zone_law="))) << set;
  }
}

TEST(AnalyzeCli, MicrosimConfigBadInputExitsTwoNamingTheKey) {
  struct Case {
    std::string set, key;
  };
  for (const Case& c :
       {Case{"analysis.dropped_discharge_veh_per_s=-1", "analysis.dropped_discharge_veh_per_s"},
        Case{"analysis.dropped_discharge_veh_per_s=1.5",  // above q_cap
             "analysis.dropped_discharge_veh_per_s"},
        Case{"analysis.typo=1", "analysis.typo"}, Case{"ramps.off_share=1.5", "ramps.off_share"},
        Case{"buffer.alpha=1.5", "buffer.alpha"}}) {
    const auto r = RunVsl({"analyze", "--config", kMicrosim4, "--set", c.set});
    EXPECT_EQ(r.code, 2) << c.set << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr("key '" + c.key + "'")) << c.set << ": " << r.output;
    EXPECT_THAT(r.output, ::testing::Not(HasSubstr("controllable="))) << c.set;
  }
  // Without [analysis]: the table is named, and what to put there.
  const std::string bad = ::testing::TempDir() + "/microsim_no_analysis.toml";
  {
    std::string text = vsl::testing::Slurp(kMicrosim4);
    text.resize(text.find("[analysis]"));
    std::ofstream(bad) << text;
  }
  const auto r = RunVsl({"analyze", "--config", bad});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("microsim_no_analysis.toml"));
  EXPECT_THAT(r.output, HasSubstr("[analysis]"));
  EXPECT_THAT(r.output, HasSubstr("vsl calibrate"));
  // In the file: its line.
  WriteEdited(kMicrosim4, "dropped_discharge_veh_per_s = 1.41244",
              "dropped_discharge_veh_per_s = 0", bad);
  const auto l = RunVsl({"analyze", "--config", bad});
  EXPECT_EQ(l.code, 2) << l.output;
  EXPECT_THAT(l.output, ::testing::ContainsRegex("microsim_no_analysis.toml:[0-9]+"));
}

// Issue 26: where the guard is on (the "off" band opts in), `vsl analyze` prints the bound
// the planner's guard computes (design::SiteGainBound); without it, nothing new.
TEST(AnalyzeCli, GuardLinesOnlyWhereTheGuardIsOn) {
  // The shipped four-lane config has the band (its policy's, issue 26): guard.enabled = false
  // gives the plain analysis.
  const auto plain = RunVsl({"analyze", "--config", kMicrosimDir + "/microsim_4lane.toml", "--set",
                             "guard.enabled=false"});
  ASSERT_EQ(plain.code, 0) << plain.output;
  EXPECT_EQ(Value(plain.output, "guard_enabled"), "");
  const auto shipped = RunVsl({"analyze", "--config", kMicrosimDir + "/microsim_4lane.toml"});
  ASSERT_EQ(shipped.code, 0) << shipped.output;
  EXPECT_EQ(Value(shipped.output, "guard_enabled"), "1");
  EXPECT_EQ(Value(shipped.output, "guard_open"), "0");
  // Four lanes: a 3.9% drop under the 5% margin, bound -1.17%: no buffer.
  const auto four =
      RunVsl({"analyze", "--config", kMicrosimDir + "/microsim_4lane.toml", "--set",
              "action.off_band_veh_per_m=0.02", "--set", "action.rho_b_min_veh_per_m=0.15", "--set",
              "action.rho_b_max_veh_per_m=0.3"});
  ASSERT_EQ(four.code, 0) << four.output;
  EXPECT_EQ(Value(four.output, "guard_enabled"), "1");
  EXPECT_EQ(Value(four.output, "guard_open"), "0");
  const double pct = std::stod(Value(four.output, "guard_rate_gain_pct"));
  EXPECT_LT(pct, -1.1);
  EXPECT_GT(pct, -1.2);
  EXPECT_EQ(Value(four.output, "guard_platoon_locks"), "0");
  // Its output otherwise as before, line for line.
  EXPECT_EQ(four.output.substr(0, plain.output.size()), plain.output);
  // One lane: the platoon lock closes it.
  const auto one = RunVsl({"analyze", "--config", kMicrosimDir + "/microsim.toml", "--set",
                           "action.off_band_veh_per_m=0.01"});
  ASSERT_EQ(one.code, 0) << one.output;
  EXPECT_EQ(Value(one.output, "zone_platoon_locks"), "1");
  EXPECT_EQ(Value(one.output, "guard_platoon_locks"), "1");
  EXPECT_EQ(Value(one.output, "guard_open"), "0");
  // The PDE default: positive, open; [guard] enabled = false turns it off.
  const auto pde =
      RunVsl({"analyze", "--config", kDefault, "--set", "action.off_band_veh_per_m=0.02"});
  ASSERT_EQ(pde.code, 0) << pde.output;
  EXPECT_EQ(Value(pde.output, "guard_open"), "1");
  EXPECT_GT(std::stod(Value(pde.output, "guard_rate_gain_veh_per_s")), 0.0);
  const auto off = RunVsl({"analyze", "--config", kDefault, "--set",
                           "action.off_band_veh_per_m=0.02", "--set", "guard.enabled=false"});
  ASSERT_EQ(off.code, 0) << off.output;
  EXPECT_EQ(Value(off.output, "guard_enabled"), "");
}

TEST(AnalyzeCli, BadGuardKeysExitTwoNamingTheKey) {
  const auto band =
      RunVsl({"analyze", "--config", kDefault, "--set", "action.off_band_veh_per_m=-1"});
  EXPECT_EQ(band.code, 2) << band.output;
  EXPECT_THAT(band.output, HasSubstr("action.off_band_veh_per_m"));
  const auto guard = RunVsl({"analyze", "--config", kDefault, "--set", "guard.enabled=3"});
  EXPECT_EQ(guard.code, 2) << guard.output;
  EXPECT_THAT(guard.output, HasSubstr("guard.enabled"));
  const auto ms = RunVsl({"analyze", "--config", kMicrosimDir + "/microsim.toml", "--set",
                          "action.off_band_veh_per_m=-0.5"});
  EXPECT_EQ(ms.code, 2) << ms.output;
  EXPECT_THAT(ms.output, HasSubstr("action.off_band_veh_per_m"));
}

}  // namespace
}  // namespace vsl
