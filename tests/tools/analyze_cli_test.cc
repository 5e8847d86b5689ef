// `vsl analyze` through the binary: the default corridor is controllable, the paper's
// alpha = 0.6 on it is not (an answer, exit 0), bad input exits 2 naming the key.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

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

}  // namespace
}  // namespace vsl
