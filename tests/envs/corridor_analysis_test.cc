// The PDE corridor's controllability report (what `vsl analyze` prints for an env config).
#include "envs/corridor_analysis.h"

#include <gtest/gtest.h>

#include <string>

#include "src/util/input_error.h"
#include "tests/envs/test_config.h"

namespace vsl::envs {
namespace {

int Count(const io::KeyValueReport& r, const std::string& group) {
  int n = 0;
  for (const auto& l : r.lines()) n += l.group == group;
  return n;
}

TEST(CorridorAnalysis, DefaultConfigReportsTheBoundAndItsTables) {
  const io::Config cfg = io::Config::LoadFile(testing::DefaultConfigPath());
  const io::KeyValueReport r = AnalyzeEnvCorridor(cfg, "default", 1.0);
  const std::string text = r.Format();
  EXPECT_EQ(text.rfind("config=default\nroad_capacity_veh_per_s=", 0), 0u) << text;
  EXPECT_NE(text.find("\nthroughput_gain_bound_pct="), std::string::npos);
  EXPECT_NE(text.find("\ncontrollable="), std::string::npos);
  EXPECT_EQ(Count(r, "severity"), 2);  // severity_min and severity_max
  EXPECT_GT(Count(r, "meter_table"), 10);
  // A coarser table has fewer rows and the same bound.
  const io::KeyValueReport coarse = AnalyzeEnvCorridor(cfg, "default", 5.0);
  EXPECT_LT(Count(coarse, "meter_table"), Count(r, "meter_table"));
}

TEST(CorridorAnalysis, BadInputIsAnInputError) {
  const io::Config cfg = io::Config::LoadFile(testing::DefaultConfigPath());
  EXPECT_THROW(AnalyzeEnvCorridor(cfg, "default", 0.0), InputError);
  const io::Config bad = io::Config::LoadFile(testing::DefaultConfigPath(), {"road.bogus_m=1"});
  try {
    AnalyzeEnvCorridor(bad, "default", 1.0);
    FAIL() << "an unknown key was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("road.bogus_m"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace vsl::envs
