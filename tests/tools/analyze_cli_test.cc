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

// The value of `key=` on its own line of out ("" when absent).
std::string Value(const std::string& out, const std::string& key) {
  const std::string k = "\n" + key + "=";
  const size_t a = ("\n" + out).find(k);
  if (a == std::string::npos) return "";
  const size_t b = a + k.size() - 1;
  return out.substr(b, out.find('\n', b) - b);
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
  struct Case { std::string set, key; };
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
  EXPECT_NEAR(std::stod(r.output.substr(r.output.find("meter_speed_mps=5 meter_flow_veh_per_s=") +
                                        39)),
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
  struct Case { std::string set, key; };
  for (const Case& c : {Case{"av.law=\"sideways\"", "av.law"},
                        Case{"av.jam_spacing_m=0", "av.jam_spacing_m"},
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
  {
    std::string text = vsl::testing::Slurp(cfg);
    const std::string from = "law = \"car_following\"";
    text.replace(text.find(from), from.size(), "law = \"sideways\"");
    std::ofstream(bad) << text;
  }
  const auto r = RunVsl({"analyze", "--config", bad});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("onelane_bad_law.toml:"));
  EXPECT_THAT(r.output, HasSubstr("key 'av.law'"));
}

}  // namespace
}  // namespace vsl
