// RoadSpec::Validate error paths, BuildRoadModel (zones, probes, dynamic zones), InitRoadData.
#include "src/model/road.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "src/util/input_error.h"

namespace vsl::model {
namespace {

using ::testing::HasSubstr;

void ExpectInvalid(const std::function<void(RoadSpec&)>& edit, const std::string& message) {
  RoadSpec spec;
  edit(spec);
  try {
    spec.Validate();
    FAIL() << "expected InputError containing '" << message << "'";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(message));
  }
}

ZoneSpec Zone(double a, double b, double v) {
  ZoneSpec z;
  z.start_m = a;
  z.end_m = b;
  z.speed_limit_mps = v;
  return z;
}

TEST(RoadTest, DefaultSpecIsValid) { EXPECT_NO_THROW(RoadSpec().Validate()); }

TEST(RoadTest, ValidateNamesTheKey) {
  ExpectInvalid([](RoadSpec& s) { s.cells = 1; }, "road.cells value 1 must be >= 2");
  ExpectInvalid([](RoadSpec& s) { s.length_m = 0; }, "road.length_m value 0 must be > 0");
  ExpectInvalid([](RoadSpec& s) { s.rho_max_veh_per_m = -1; }, "road.rho_max_veh_per_m");
  ExpectInvalid([](RoadSpec& s) { s.speed_limit_mps = 0; }, "road.speed_limit_mps");
  ExpectInvalid([](RoadSpec& s) { s.cfl = 0; }, "sim.cfl value 0 must be in (0, 1]");
  ExpectInvalid([](RoadSpec& s) { s.cfl = 1.5; }, "sim.cfl value 1.5 must be in (0, 1]");
  ExpectInvalid([](RoadSpec& s) { s.inflow_veh_per_s = -0.1; }, "boundary.inflow_veh_per_s");
  ExpectInvalid([](RoadSpec& s) { s.zones = {Zone(0, 3500, 10)}; },
                "road.zone[0].end_m value 3500 must be inside the road");
  ExpectInvalid(
      [](RoadSpec& s) {
        s.zones = {Zone(0, 10, 10), Zone(-5, 10, 10)};
      },
      "road.zone[1].start_m value -5");
  ExpectInvalid([](RoadSpec& s) { s.zones = {Zone(100, 100, 10)}; },
                "road.zone[0].end_m value 100 must be > start_m = 100");
  ExpectInvalid([](RoadSpec& s) { s.zones = {Zone(0, 10, 0)}; },
                "road.zone[0].speed_limit_mps value 0 must be > 0");
  ExpectInvalid([](RoadSpec& s) { s.probes_m = {3001}; }, "road.probes_m[0] value 3001");
}

TEST(RoadTest, ValidateDynamicLaw) {
  auto dyn = [](double onset, double full, double vc) {
    return [=](RoadSpec& s) {
      ZoneSpec z = Zone(2000, 2600, 30);
      z.dynamic = true;
      z.law = {onset, full, vc, {}, {}};
      s.zones = {z};
    };
  };
  ExpectInvalid(dyn(0.1, 0.1, 10), "road.zone[0].full_density_veh_per_m value 0.1 must be >");
  ExpectInvalid(dyn(-0.1, 0.2, 10), "road.zone[0].onset_density_veh_per_m");
  ExpectInvalid(dyn(0.1, 0.5, 10), "must be <= road.rho_max_veh_per_m");
  ExpectInvalid(dyn(0.1, 0.2, 0), "road.zone[0].congested_speed_limit_mps value 0");
  ExpectInvalid(dyn(0.1, 0.2, 40), "must be <= speed_limit_mps = 30");
  RoadSpec ok;
  dyn(0.05, 0.25, 10)(ok);
  EXPECT_NO_THROW(ok.Validate());
}

TEST(RoadTest, BuildAppliesZonesByCellCentreLaterOverride) {
  RoadSpec s;
  s.length_m = 100;
  s.cells = 10;  // centres 5, 15, ..., 95
  s.speed_limit_mps = 30;
  s.zones = {Zone(20, 60, 15), Zone(40, 51, 10)};
  s.probes_m = {0, 24, 26, 100};
  const RoadModel m = BuildRoadModel(s);
  EXPECT_DOUBLE_EQ(m.dx, 10);
  const double expected[] = {30, 30, 15, 15, 10, 15, 30, 30, 30, 30};
  for (int j = 0; j < 10; ++j) EXPECT_DOUBLE_EQ(m.gamma[j], expected[j]) << j;
  EXPECT_EQ(m.probe_faces, (std::vector<int>{0, 2, 3, 10}));
  EXPECT_TRUE(m.dynamic_zones.empty());
}

TEST(RoadTest, BuildDynamicZoneCells) {
  RoadSpec s;
  s.length_m = 100;
  s.cells = 10;
  ZoneSpec z = Zone(20, 60, 30);
  z.dynamic = true;
  z.law = {0.05, 0.25, 10, {}, {}};
  s.zones = {z, Zone(40, 50, 20)};  // a static zone overrides the dynamic one in cell 4
  const RoadModel m = BuildRoadModel(s);
  ASSERT_EQ(m.dynamic_zones.size(), 2u);
  EXPECT_EQ(m.dynamic_zones[0].first_cell, 2);
  EXPECT_EQ(m.dynamic_zones[0].last_cell, 4);
  EXPECT_EQ(m.dynamic_zones[1].first_cell, 5);
  EXPECT_EQ(m.dynamic_zones[1].last_cell, 6);
  EXPECT_DOUBLE_EQ(m.gamma[4], 20);
}

TEST(RoadTest, InitRoadDataAndMass) {
  RoadSpec s;
  s.length_m = 100;
  s.cells = 4;
  s.probes_m = {50};
  const RoadModel m = BuildRoadModel(s);
  const RoadData d = InitRoadData(m, {0.1, 0.2, 0.3, 0.0});
  EXPECT_DOUBLE_EQ(d.Mass(m.dx), 15.0);
  EXPECT_EQ(d.gamma, m.gamma);
  EXPECT_EQ(d.cum_probe_veh.size(), 1u);
  EXPECT_THROW(InitRoadData(m, {0.1}), InputError);
  EXPECT_THROW(InitRoadData(m, {0.1, 0.5, 0.1, 0.1}), InputError);
}

}  // namespace
}  // namespace vsl::model
