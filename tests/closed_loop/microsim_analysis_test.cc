// The SUMO corridor's controllability report (`vsl analyze` of a microsim config).
#include "src/closed_loop/microsim_analysis.h"

#include <gtest/gtest.h>

#include <string>

#include "src/util/input_error.h"

namespace vsl::closed_loop {
namespace {

std::string Config(const std::string& name) {
  return std::string(VSL_SOURCE_DIR) + "/configs/" + name;
}

TEST(MicrosimAnalysis, PicksTheMicrosimConfigs) {
  EXPECT_TRUE(IsMicrosimConfig(io::Config::LoadFile(Config("microsim.toml"))));
  EXPECT_FALSE(IsMicrosimConfig(io::Config::LoadFile(Config("default.toml"))));
}

TEST(MicrosimAnalysis, ReportsTheBoundAndTheDesign) {
  const io::Config cfg = io::Config::LoadFile(Config("microsim.toml"));
  const std::string text = AnalyzeMicrosimCorridor(cfg, "m", 1.0).Format();
  EXPECT_EQ(text.rfind("config=m\nscenario=microsim\nlanes=", 0), 0u) << text;
  EXPECT_NE(text.find("\ndesign_meter_flow_veh_per_s="), std::string::npos);
  EXPECT_NE(text.find(" at_bottleneck_veh_per_s="), std::string::npos);
  EXPECT_NE(text.find("\ncontrollable="), std::string::npos);
}

TEST(MicrosimAnalysis, ADropAboveTheCapacityIsAnInputErrorNamingTheKey) {
  const io::Config cfg =
      io::Config::LoadFile(Config("microsim.toml"), {"analysis.dropped_discharge_veh_per_s=5"});
  try {
    AnalyzeMicrosimCorridor(cfg, "m", 1.0);
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("analysis.dropped_discharge_veh_per_s"),
              std::string::npos);
  }
}

}  // namespace
}  // namespace vsl::closed_loop
