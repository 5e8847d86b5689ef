#include "src/control/control_options.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <string>
#include <utility>
#include <vector>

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

// The key lists of every table (control_options.cc): types, bounds, names of a closed set
// and unknown keys, in the wording of the hand-written parser they replaced.
TEST(PlannerOptionsTest, ErrorMessagesOfEveryTable) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"fusion_cell_m = \"wide\"\n",
       "p.toml:2: key 'planner.fusion_cell_m': expected a number, got string"},
      {"density_channel = 1\n",
       "p.toml:2: key 'planner.density_channel': expected true or false, got integer"},
      {"max_gap_m = -1.0\n", "p.toml:2: key 'planner.max_gap_m': must be finite and > 0, got -1"},
      {"[buffer]\nmode = \"eager\"\n",
       "p.toml:3: key 'buffer.mode': unknown value \"eager\" (expected one of \"paper\", "
       "\"preventive\")"},
      {"[buffer]\nav_law = \"idm\"\n",
       "p.toml:3: key 'buffer.av_law': unknown value \"idm\" (expected one of \"alpha\", "
       "\"car_following\")"},
      {"[buffer]\ngap_elsewhere = -1\n",
       "p.toml:3: key 'buffer.gap_elsewhere': value -1 must be 0, 1 or 2"},
      {"[buffer]\nalpha = \"high\"\n",
       "p.toml:3: key 'buffer.alpha': expected a number, got string"},
      {"[buffer]\nbogus = 1\n", "p.toml:3: key 'buffer.bogus': unknown key"},
      {"[mpc]\nmax_iterations = 0\n",
       "p.toml:3: key 'mpc.max_iterations': must be an integer in [1, 100000], got 0"},
      {"[mpc]\ntolerance = \"tight\"\n",
       "p.toml:3: key 'mpc.tolerance': expected a number, got string"},
      {"[mpc]\nhorizon = 1.0\n", "p.toml:3: key 'mpc.horizon': unknown key"},
      {"[bottleneck]\npersistence_updates = 1\n",
       "p.toml:3: key 'bottleneck.persistence_updates': value 1 out of range [2, 1000]"},
      {"[bottleneck]\npersistence_updates = 20000000\n",
       "p.toml:3: key 'bottleneck.persistence_updates': value 20000000 out of range [2, 1000]"},
      {"[bottleneck]\nidentify_on = \"pings\"\n",
       "p.toml:3: key 'bottleneck.identify_on': unknown value \"pings\" (expected \"segments\" or "
       "\"fused\")"},
      {"[bottleneck]\nknown_m = 3\n",
       "p.toml:3: key 'bottleneck.known_m': expected an array of numbers, got integer"},
      {"[bottleneck]\nidentify = \"yes\"\n",
       "p.toml:3: key 'bottleneck.identify': expected true or false, got string"},
      {"[smoothing]\nkernel = \"box\"\n",
       "p.toml:3: smoothing.kernel: unknown kernel \"box\" (expected uniform, gaussian, triangular "
       "or quartic)"},
      {"[smoothing]\nsigma_m = \"wide\"\n",
       "p.toml:3: key 'smoothing.sigma_m': expected a number, got string"},
      {"[guard]\nenabled = 2\n",
       "p.toml:3: key 'guard.enabled': expected true or false, got integer"},
      {"[fd]\ngamma_mps = \"fast\"\n",
       "p.toml:3: key 'fd.gamma_mps': expected a number, got string"},
      {"[fd]\ncalibration_fit = \"flow\"\n",
       "p.toml:3: key 'fd.calibration_fit': only allowed together with calibration_csv"},
  };
  for (const auto& [text, want] : cases)
    EXPECT_EQ(ControlConfigError("[planner]\n" + text), want) << text;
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
