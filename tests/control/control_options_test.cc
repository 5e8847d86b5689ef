#include "src/control/control_options.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

#include "src/io/config.h"
#include "src/util/input_error.h"
#include "tests/control/test_planner.h"

namespace vsl::control {
namespace {

using ::testing::HasSubstr;

TEST(PlannerOptionsTest, ShippedConfigIsValidAndFullyUsed) {
  io::Config c = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/planner.toml");
  const ControlOptions o = ParseControlOptions(c);
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
  EXPECT_DOUBLE_EQ(o.length_m(), 15000.0);
  EXPECT_EQ(o.lane_nums, (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(o.Grid().size(), 151u);
  EXPECT_DOUBLE_EQ(o.Grid().back(), 15000.0);
}

TEST(PlannerOptionsTest, GridEndsAtTheCorridorEnd) {
  ControlOptions o;
  o.start_m = 100.0;
  o.end_m = 350.0;
  o.grid_step_m = 100.0;
  EXPECT_EQ(o.Grid(), (std::vector<double>{100, 200, 300, 350}));
}

TEST(PlannerOptionsTest, ErrorsNameKeyAndLine) {
  EXPECT_THAT(ControlConfigError("[planner]\nlanes = 2\nlane_nums = [1, 2, 3]\n"),
              HasSubstr("p.toml:3: key 'planner.lane_nums': has 3 labels but lanes = 2"));
  EXPECT_THAT(ControlConfigError("[planner]\nlane_nums = [1, 1]\n"),
              HasSubstr("duplicate label 1"));
  EXPECT_THAT(ControlConfigError("[planner]\nstart_m = 10.0\nend_m = 5.0\n"),
              HasSubstr("key 'planner.end_m'"));
  EXPECT_THAT(ControlConfigError("[planner]\ngrid_step = 100.0\n"), HasSubstr("planner.grid_step"));
  EXPECT_THAT(ControlConfigError("[planner]\n[buffer]\ndecel_mps2 = -1.0\n"),
              HasSubstr("buffer.decel_mps2"));
  EXPECT_THAT(ControlConfigError("[planner]\n[buffer]\ngap_in_buffer = 3\n"),
              HasSubstr("key 'buffer.gap_in_buffer'"));
  EXPECT_THAT(ControlConfigError("[planner]\n[smoothing]\nkernel = \"box\"\n"),
              HasSubstr("p.toml:3"));
  EXPECT_THAT(ControlConfigError("[smoothing]\nwindow_m = 100.0\n"), HasSubstr("[planner]"));
  EXPECT_EQ(ControlConfigError("[planner]\nlanes = 2\n"), "no error");
}

TEST(PlannerOptionsTest, FdCalibrationFromCsv) {
  const std::string dir = ::testing::TempDir();
  const std::string csv = dir + "/fd_samples_" + std::to_string(::getpid()) + ".csv";
  {
    std::ofstream f(csv);
    f << "density_veh_per_m,speed_mps\n";
    for (double r = 0.0; r <= 0.35; r += 0.05) f << r << "," << 25.0 * (1.0 - r / 0.5) << "\n";
  }
  io::Config c =
      io::Config::FromString("[planner]\n[fd]\ncalibration_csv = \"" + csv + "\"\n", "p.toml");
  const ControlOptions o = ParseControlOptions(c);
  c.CheckAllKeysUsed();
  EXPECT_NEAR(o.design.fd.gamma_mps, 25.0, 1e-9);
  EXPECT_NEAR(o.design.fd.rho_max_veh_per_m, 0.5, 1e-9);
  EXPECT_THAT(ControlConfigError("[planner]\n[fd]\ncalibration_csv = \"x.csv\"\ngamma_mps = 3.0\n"),
              HasSubstr("not allowed together with calibration_csv"));
}

}  // namespace
}  // namespace vsl::control
