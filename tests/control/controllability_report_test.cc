// Report fields of the controllability bound: the meter table's speeds, the verdict.
#include "src/control/controllability_report.h"

#include <gtest/gtest.h>

#include "src/util/input_error.h"

namespace vsl::control {
namespace {

TEST(ControllabilityReport, MeterTableSpeedsStopBelowTheFreeSpeed) {
  design::GreenshieldsFd fd;
  fd.gamma_mps = 3.0;
  EXPECT_EQ(MeterTableSpeeds(fd, 1.0), (std::vector<double>{0.0, 1.0, 2.0}));
  EXPECT_EQ(MeterTableSpeeds(fd, 2.5), (std::vector<double>{0.0, 2.5}));
  EXPECT_THROW(MeterTableSpeeds(fd, 0.0), InputError);
  EXPECT_THROW(MeterTableSpeeds(fd, -1.0), InputError);
}

TEST(ControllabilityReport, VerdictCarriesTheReasonOnlyWhenNotControllable) {
  design::ControllabilityReport r;
  r.controllable = true;
  io::KeyValueReport yes;
  AddVerdict(r, &yes);
  EXPECT_EQ(yes.Format(), "controllable=1\n");
  r.controllable = false;
  r.reason = "the meter ceiling is below the dropped discharge";
  io::KeyValueReport no;
  AddVerdict(r, &no);
  EXPECT_EQ(no.Format(),
            "controllable=0\nreason=the meter ceiling is below the dropped discharge\n");
}

TEST(ControllabilityReport, MeterLawNamesTheLaw) {
  design::ControllabilityInput in;
  in.law.alpha = 0.5;
  io::KeyValueReport a;
  AddMeterLaw(in, 2.0, &a);
  EXPECT_EQ(a.Format(), "road_capacity_veh_per_s=2\nav_law=alpha\nalpha=0.5\n");
  in.law.car_following = true;
  io::KeyValueReport cf;
  AddMeterLaw(in, 2.0, &cf);
  EXPECT_EQ(
      cf.Format(),
      "road_capacity_veh_per_s=2\nav_law=car_following\njam_spacing_m=7\ntime_headway_s=1.2\n");
}

}  // namespace
}  // namespace vsl::control
