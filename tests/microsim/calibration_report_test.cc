// `vsl calibrate`'s fits, fragment and PDE twin (calibration_report.h) on synthetic run
// records of the paper's world (configs/microsim_paper.toml): free-flow cells only.
#include "src/microsim/calibration_report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "src/io/config.h"
#include "src/microsim/scenario.h"
#include "src/util/input_error.h"

namespace vsl::microsim {
namespace {

using ::testing::HasSubstr;

const std::string kPaper = std::string(VSL_SOURCE_DIR) + "/configs/microsim_paper.toml";
const std::string kBase = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";

// A `none` record of the paper's world whose Edie cells all sit at one free-flow state:
// density rho everywhere, speed v (flow rho v), every minute of the hour.
RunRecordCells FreeRun(const std::string& path, double rho, double v,
                       const std::vector<std::string>& sets = {}) {
  RunRecordCells r;
  r.path = path;
  r.controller = "none";
  const io::Config c = io::Config::LoadFile(kPaper, sets);
  r.config_toml = c.ToToml();
  r.sim = ParseMicrosimOptions(c);
  for (double x = 50.0; x < r.sim.length_m; x += 100.0) r.edie.x_m.push_back(x);
  for (double t = 30.0; t < r.sim.duration_s; t += 60.0) r.edie.t_s.push_back(t);
  const std::size_t n = r.edie.nx() * r.edie.nt();
  r.edie.density_veh_per_m.assign(n, rho);
  r.edie.flow_veh_per_s.assign(n, rho * v);
  r.edie.speed_mps.assign(n, v);
  r.speed_map = r.edie;
  return r;
}

TEST(CalibrationReportTest, ThePaperWorldsTwinFromFreeFlowRuns) {
  const double rho = 0.0134, v = 30.5;
  const std::vector<RunRecordCells> runs = {FreeRun("a.h5", rho, v), FreeRun("b.h5", rho, v)};
  const CalibrationOptions o;
  const Calibration c = Calibrate(runs, o);
  // One density: no two-parameter fit; the jam density is the IDM's 1 / (s0 + l) and gamma
  // the one-parameter least squares, here exact: v = gamma (1 - rho / rho_max).
  EXPECT_TRUE(c.fd_at_jam);
  EXPECT_TRUE(c.tabulated);
  EXPECT_EQ(c.twin_fd.rho_max_veh_per_m, 1.0 / 6.0);
  EXPECT_NEAR(c.twin_fd.gamma_mps, v / (1.0 - 6.0 * rho), 1e-9);
  EXPECT_EQ(c.table.density_veh_per_m.size(), 121u);
  EXPECT_EQ(c.fd_files, (std::vector<std::string>{"a.h5", "b.h5"}));

  const std::string fragment = CalibrationReportToml(c, o);
  EXPECT_THAT(fragment, HasSubstr("# FD and zone from: a.h5, b.h5"));
  EXPECT_THAT(fragment, HasSubstr("jam density fixed at the humans' IDM jam density"));
  EXPECT_EQ(
      io::Config::FromString(fragment, "fit").root().GetTable("fd")->GetDouble("rho_max_veh_per_m"),
      0.166667);  // the fragment's 6 digits

  const io::Config base = io::Config::LoadFile(kBase);
  const std::string twin = TwinConfigToml(c, base, "configs/default.toml");
  const io::Config t = io::Config::FromString(twin, "twin");
  const auto cal = t.root().GetTable("calibration");
  ASSERT_TRUE(cal.has_value());
  EXPECT_EQ(cal->GetString("run_records"), "a.h5, b.h5");
  EXPECT_EQ(cal->GetString("base_config"), "configs/default.toml");
  const auto road = t.root().GetTable("road");
  EXPECT_EQ(road->GetDouble("rho_max_veh_per_m"), 1.0 / 6.0);  // round trip, all 17 digits
  EXPECT_EQ(road->GetDouble("speed_limit_mps"), c.twin_fd.gamma_mps);
  EXPECT_EQ(road->GetInt("cells"), 140);
  const auto zone = road->GetTableArray("zone").at(0);
  EXPECT_EQ(zone.GetDoubleArray("table_speed_mps"), c.table.speed_mps);
  EXPECT_FALSE(zone.Has("onset_density_veh_per_m"));
  // The episode starts at the free-flow density of 1492 veh/h on the fitted FD.
  const double q0 = 1492.0 / 3600.0;
  const double r0 = t.root().GetTable("episode")->GetDouble("initial_density_min_veh_per_m");
  EXPECT_NEAR(c.twin_fd.gamma_mps * r0 * (1.0 - 6.0 * r0), q0, 1e-12);
  EXPECT_EQ(t.root().GetTable("episode")->GetDouble("duration_s"), 3600.0);
  // One lane, no passing; the planner's AV law of the world's [buffer] (s0 + l, T).
  const auto av = t.root().GetTable("av");
  EXPECT_EQ(av->GetString("law"), "car_following");
  EXPECT_FALSE(av->GetBool("passing"));
  EXPECT_EQ(av->GetDouble("jam_spacing_m"), 6.0);
  EXPECT_EQ(av->GetDouble("penetration"), 0.04);
  // The world's planner tables, without the keys an env config does not take.
  EXPECT_EQ(t.root().GetTable("fd")->GetDouble("gamma_mps"), 27.4886);
  EXPECT_FALSE(t.root().GetTable("buffer")->Has("av_law"));
  EXPECT_FALSE(t.root().GetTable("planner")->Has("end_m"));
  EXPECT_EQ(t.root().GetTable("action")->GetDouble("off_band_veh_per_m"), 0.01);
  // The base's pipeline and training, with the world's latency; not the base's run dir.
  EXPECT_EQ(t.root().GetTable("observation")->GetString("density_source"), "fd");
  EXPECT_TRUE(t.root().GetTable("train").has_value());
  EXPECT_FALSE(t.root().GetTable("output").has_value());
}

TEST(CalibrationReportTest, BadInputNamesTheFileAndField) {
  const CalibrationOptions o;
  EXPECT_THROW(Calibrate({}, o), InputError);
  try {
    Calibrate(
        {FreeRun("a.h5", 0.0134, 30.5), FreeRun("b.h5", 0.0134, 30.5, {"corridor.length_m=13000"})},
        o);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("b.h5: config corridor.length_m: 13000 differs"));
  }
  // The authors' platoon has no PDE twin.
  const Calibration p = Calibrate({FreeRun("p.h5", 0.0134, 30.5, {"demand.mode=platoon"})}, o);
  const io::Config base = io::Config::LoadFile(kBase);
  try {
    TwinConfigToml(p, base, "base.toml");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("p.h5: config demand.mode"));
  }
  // A base without [train].
  const Calibration c = Calibrate({FreeRun("a.h5", 0.0134, 30.5)}, o);
  const io::Config thin = io::Config::FromString("[observation]\n[control]\n", "thin.toml");
  try {
    TwinConfigToml(c, thin, "thin.toml");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("thin.toml: missing table [agent]"));
  }
}

}  // namespace
}  // namespace vsl::microsim
