// The moving meter against its closed form and the gain bound (controllability.h).
#include "src/design/controllability.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <tuple>

#include "src/model/flux.h"
#include "src/util/input_error.h"

namespace vsl::design {
namespace {

GreenshieldsFd Fd(double gamma, double rho_max) {
  GreenshieldsFd fd;
  fd.gamma_mps = gamma;
  fd.rho_max_veh_per_m = rho_max;
  return fd;
}

// The definition it closes: F_alpha(w) + w rho_chk(w) from src/model/flux.h.
double Definition(const GreenshieldsFd& fd, double alpha, double w) {
  const double g = fd.gamma_mps, rm = fd.rho_max_veh_per_m;
  return model::ConstraintFlux(g, rm, alpha, w) + w * model::RhoCheck(g, rm, alpha, w);
}

TEST(MeterFlow, CeilingIsAlphaTimesCapacityAtRest) {
  for (double alpha : {0.3, 0.6, 0.75, 0.9}) {
    const GreenshieldsFd fd = Fd(30.0, 0.4);
    EXPECT_NEAR(MeterFlow(fd, alpha, 0.0), alpha * 3.0, 1e-12) << alpha;
    EXPECT_NEAR(MeterFlow(fd, alpha, 30.0), 0.0, 1e-12);
  }
}

// The rows of the buffer-gain issue, on the old default road (Q_max = 3.0 veh/s).
TEST(MeterFlow, IssueRowsOnTheOldDefaultRoad) {
  const GreenshieldsFd fd = Fd(30.0, 0.4);
  struct Row {
    double alpha, w, q;
  };
  for (const Row& r : {Row{0.6, 0.0, 1.80}, Row{0.6, 5.0, 1.56}, Row{0.6, 10.0, 1.29},
                       Row{0.75, 0.0, 2.25}, Row{0.75, 5.0, 1.98}, Row{0.75, 8.0, 1.80},
                       Row{0.9, 0.0, 2.70}, Row{0.9, 10.0, 2.11}, Row{0.9, 15.0, 1.70}}) {
    EXPECT_NEAR(MeterFlow(fd, r.alpha, r.w), r.q, 0.005) << r.alpha << " " << r.w;
    EXPECT_NEAR(MeterFlow(fd, r.alpha, r.w), Definition(fd, r.alpha, r.w), 1e-12);
  }
}

TEST(MeterFlow, StrictlyDecreasingAndInvertedByMeterSpeed) {
  const GreenshieldsFd fd = Fd(30.0, 0.32);
  for (double alpha : {0.2, 0.75, 0.95}) {
    double prev = MeterFlow(fd, alpha, 0.0);
    for (double w = 0.25; w <= 30.0; w += 0.25) {
      const double q = MeterFlow(fd, alpha, w);
      EXPECT_LT(q, prev) << alpha << " " << w;
      prev = q;
      const auto back = MeterSpeed(fd, alpha, q);
      ASSERT_TRUE(back.has_value());
      EXPECT_NEAR(*back, w, 1e-9);
    }
    EXPECT_FALSE(MeterSpeed(fd, alpha, alpha * 2.4 * 1.0001).has_value());
    EXPECT_DOUBLE_EQ(*MeterSpeed(fd, alpha, 0.0), 30.0);
  }
}

TEST(FreeDensityAtFlow, InvertsTheFreeBranch) {
  const GreenshieldsFd fd = Fd(30.0, 0.32);
  for (double q : {0.1, 1.0, 1.55, 2.39}) {
    const double r = FreeDensityAtFlow(fd, q);
    EXPECT_LE(r, 0.16);
    EXPECT_NEAR(fd.Flux(r), q, 1e-12);
  }
  EXPECT_EQ(FreeDensityAtFlow(fd, 0.0), 0.0);
  EXPECT_EQ(FreeDensityAtFlow(fd, 5.0), 0.16);
}

ControllabilityInput DefaultLike() {
  ControllabilityInput in;
  in.road = Fd(30.0, 0.32);
  in.law.alpha = 0.75;
  in.metered_capacity_veh_per_s = 1.633;
  in.dropped_discharge_veh_per_s = 1.44;
  in.min_speed_mps = 2.0;
  in.margin = 0.05;
  // 1.2 veh/s, a 1200 s surge at 1.8, then 1.5 (between q_drop and q_cap) to the end.
  in.demand = [](double t) { return t < 600.0 ? 1.2 : t < 1800.0 ? 1.8 : 1.5; };
  in.duration_s = 5400.0;
  return in;
}

TEST(AnalyzeControllability, BoundFromMeterAndDrop) {
  const ControllabilityReport r = AnalyzeControllability(DefaultLike());
  EXPECT_NEAR(r.road_capacity_veh_per_s, 2.4, 1e-12);
  EXPECT_NEAR(r.meter_ceiling_veh_per_s, 1.8, 1e-12);
  EXPECT_NEAR(r.meter_target_veh_per_s, 0.95 * 1.633, 1e-12);
  EXPECT_NEAR(r.best_meter_flow_veh_per_s, 0.95 * 1.633, 1e-12);
  EXPECT_NEAR(MeterFlow(DefaultLike().road, 0.75, r.best_meter_speed_mps),
              r.best_meter_flow_veh_per_s, 1e-9);
  EXPECT_NEAR(r.rate_gain_bound_veh_per_s, 0.95 * 1.633 - 1.44, 1e-12);
  EXPECT_NEAR(r.excess_volume_veh, (1.8 - 1.633) * 1200.0, 1e-6);
  // Point queues by hand: none breaks down at t = 600 and serves 1.44 from then on (the
  // queue never clears: demand >= 1.5 > 1.44); the meter serves 1.2 then q_b = 1.55135
  // until the end (its queue of 0.249 * 1200 grows by 1.5 - 1.551 < 0: it drains from
  // 1800 s at 0.051 veh/s and lasts the episode).
  EXPECT_NEAR(r.none_served_veh, 1.2 * 600.0 + 1.44 * 4800.0, 1e-6);
  EXPECT_NEAR(r.meter_served_veh, 1.2 * 600.0 + 0.95 * 1.633 * 4800.0, 1e-6);
  EXPECT_GT(r.throughput_gain_bound_pct, 5.0);
  EXPECT_TRUE(r.controllable);
  EXPECT_TRUE(r.reason.empty());
}

TEST(AnalyzeControllability, MeterCeilingAtTheDropIsNotControllable) {
  ControllabilityInput in = DefaultLike();
  in.law.alpha = 0.6;  // alpha Q_max = 1.44 = q_drop
  const ControllabilityReport r = AnalyzeControllability(in);
  EXPECT_FALSE(r.controllable);
  EXPECT_EQ(r.rate_gain_bound_veh_per_s, 0.0);
  EXPECT_NE(r.reason.find("meter ceiling"), std::string::npos) << r.reason;
}

TEST(AnalyzeControllability, SlowestSpeedAndDemandReasons) {
  ControllabilityInput in = DefaultLike();
  in.min_speed_mps = 9.0;  // q_meter(9) = 1.386 < 1.44
  EXPECT_NE(AnalyzeControllability(in).reason.find("slowest allowed speed"), std::string::npos);
  in = DefaultLike();
  in.demand = [](double) { return 1.5; };
  const ControllabilityReport r = AnalyzeControllability(in);
  EXPECT_FALSE(r.controllable);
  EXPECT_NE(r.reason.find("never exceeds"), std::string::npos) << r.reason;
  EXPECT_NEAR(r.throughput_gain_bound_pct, 0.0, 1e-12);
}

TEST(AnalyzeControllability, BadInputThrows) {
  ControllabilityInput in = DefaultLike();
  in.law.alpha = 1.0;
  EXPECT_THROW(AnalyzeControllability(in), InputError);
  in = DefaultLike();
  in.dropped_discharge_veh_per_s = 2.0;  // above the metered capacity
  EXPECT_THROW(AnalyzeControllability(in), InputError);
  in = DefaultLike();
  in.demand = nullptr;
  EXPECT_THROW(AnalyzeControllability(in), InputError);
}

// ---------------------------------------------------------------------------------------
// The one-lane car-following law (MeterLaw, issue 16) on configs/onelane.toml's fit.

MeterLaw OneLaneLaw() {
  MeterLaw law;
  law.car_following = true;
  law.jam_spacing_m = 7.78199;
  law.time_headway_s = 1.1108;
  return law;
}

TEST(CarFollowingMeter, IsTheCarFollowingFlowUpToThePeak) {
  const GreenshieldsFd fd = Fd(31.7512, 0.0874373);
  const MeterLaw law = OneLaneLaw();
  const MeterPeak peak = MeterCeiling(fd, law, 0.0);
  // The peak: q_cf(w*) = the tangent state's flux rho_max (gamma^2 - w*^2) / (4 gamma).
  const double w = peak.speed_mps;
  EXPECT_NEAR(w / (law.jam_spacing_m + w * law.time_headway_s),
              0.0874373 * (31.7512 * 31.7512 - w * w) / (4.0 * 31.7512), 1e-9);
  EXPECT_NEAR(peak.flow_veh_per_s, w / (law.jam_spacing_m + w * law.time_headway_s), 1e-9);
  EXPECT_EQ(MeterFlow(fd, law, 0.0), 0.0);  // a stopped AV blocks the lane
  double prev = 0.0;
  for (double v = 0.5; v < w - 0.01; v += 0.5) {
    const double q = MeterFlow(fd, law, v);
    EXPECT_NEAR(q, v / (law.jam_spacing_m + v * law.time_headway_s), 1e-12 * q + 1e-15) << v;
    EXPECT_GT(q, prev) << v;  // a faster AV passes more (the alpha law: less)
    prev = q;
    // The inverse on the increasing branch: w = q s / (1 - q T).
    const std::optional<double> back = MeterSpeed(fd, law, q);
    ASSERT_TRUE(back.has_value()) << v;
    EXPECT_NEAR(*back, v, 1e-9) << v;
  }
  EXPECT_FALSE(MeterSpeed(fd, law, peak.flow_veh_per_s * 1.01).has_value());
  EXPECT_EQ(*MeterSpeed(fd, law, 0.0), 0.0);
  // Past the peak the AV constrains nothing (alpha 1): the tangent flux, decreasing.
  EXPECT_NEAR(MeterFlow(fd, law, 20.0), 0.0874373 * (31.7512 * 31.7512 - 400.0) / (4.0 * 31.7512),
              1e-12);
  // With w_min above w*, the best the meter holds is its flow at w_min.
  EXPECT_EQ(MeterCeiling(fd, law, 20.0).speed_mps, 20.0);
}

TEST(AnalyzeControllability, OneLaneCarFollowingBound) {
  ControllabilityInput in;
  in.road = Fd(31.7512, 0.0874373);
  in.law = OneLaneLaw();
  in.metered_capacity_veh_per_s = 0.394935;
  in.dropped_discharge_veh_per_s = 0.3666;
  in.min_speed_mps = 2.0;
  in.margin = 0.05;
  in.demand = [](double t) { return t < 900.0 ? 0.31 : t < 1800.0 ? 0.445 : 0.38; };
  in.duration_s = 5400.0;
  const ControllabilityReport r = AnalyzeControllability(in);
  const double q_t = 0.95 * 0.394935;
  EXPECT_NEAR(r.meter_target_veh_per_s, q_t, 1e-15);
  EXPECT_NEAR(r.best_meter_flow_veh_per_s, q_t, 1e-15);
  // The release speed: the platoon behind an AV at w flows at q_t.
  const double w_t = q_t * 7.78199 / (1.0 - q_t * 1.1108);
  EXPECT_NEAR(r.best_meter_speed_mps, w_t, 1e-9);
  EXPECT_NEAR(r.useful_speed_hi_mps, w_t, 1e-9);
  EXPECT_NEAR(r.useful_speed_lo_mps, 0.3666 * 7.78199 / (1.0 - 0.3666 * 1.1108), 1e-9);
  EXPECT_NEAR(r.rate_gain_bound_veh_per_s, q_t - 0.3666, 1e-12);
  EXPECT_GT(r.meter_ceiling_veh_per_s, q_t);
  EXPECT_GT(r.meter_ceiling_speed_mps, w_t);
  EXPECT_TRUE(r.controllable) << r.reason;
  // An AV law whose peak stays below the drop cannot help (and says so).
  ControllabilityInput slow = in;
  slow.law.time_headway_s = 3.0;  // q_cf < 1/T = 0.333 < q_drop
  const ControllabilityReport n = AnalyzeControllability(slow);
  EXPECT_FALSE(n.controllable);
  EXPECT_NE(n.reason.find("meter ceiling max_w q_meter(w)"), std::string::npos) << n.reason;
  // Bad law parameters are named.
  ControllabilityInput bad = in;
  bad.law.jam_spacing_m = 0.0;
  try {
    AnalyzeControllability(bad);
    ADD_FAILURE() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("jam_spacing_m"), std::string::npos) << e.what();
  }
}

// Step 4: a weave between the meter and the bottleneck. 90% of the metered flow passes the
// bottleneck and 0.2 veh/s join unmetered, so the AVs need only meter (q_best - 0.2) / 0.9.
TEST(AnalyzeControllability, FlowsBetweenTheMeterAndTheBottleneck) {
  ControllabilityInput in = DefaultLike();
  in.through_share = 0.9;
  in.joining_veh_per_s = 0.2;
  const ControllabilityReport r = AnalyzeControllability(in);
  const double q_t = 0.95 * 1.633;
  EXPECT_NEAR(r.best_meter_flow_veh_per_s, q_t, 1e-12);  // the bottleneck flow
  EXPECT_NEAR(r.best_metered_flow_veh_per_s, (q_t - 0.2) / 0.9, 1e-12);
  EXPECT_NEAR(0.9 * MeterFlow(in.road, 0.75, r.best_meter_speed_mps) + 0.2, q_t, 1e-9);
  // The meter flows less, so its AVs drive faster than without the weave.
  EXPECT_GT(r.best_meter_speed_mps, AnalyzeControllability(DefaultLike()).best_meter_speed_mps);
  EXPECT_NEAR(0.9 * MeterFlow(in.road, 0.75, r.useful_speed_hi_mps) + 0.2, 1.44, 1e-9);
  EXPECT_NEAR(r.rate_gain_bound_veh_per_s, q_t - 1.44, 1e-12);
  EXPECT_NEAR(r.meter_ceiling_veh_per_s, 1.8, 1e-12);  // a meter flow, unchanged
  EXPECT_TRUE(r.controllable) << r.reason;
  // alpha = 0.55: the ceiling 1.32 reaches the bottleneck as 0.9 x 1.32 + 0.2 = 1.388, not
  // above q_drop. With 0.3 joining, 1.488 is; but an AV at w_min = 2 m/s meters 1.24818, which
  // gives 1.42336 there: still not. At w_min = 0 the bottleneck gets min(q_t, 1.488) = 1.488.
  in.law.alpha = 0.55;
  const ControllabilityReport low = AnalyzeControllability(in);
  EXPECT_FALSE(low.controllable);
  EXPECT_NE(low.reason.find("1.32 veh/s (1.388 at the bottleneck) does not exceed"),
            std::string::npos)
      << low.reason;
  in.joining_veh_per_s = 0.3;
  const ControllabilityReport at_min = AnalyzeControllability(in);
  EXPECT_FALSE(at_min.controllable);
  EXPECT_NE(at_min.reason.find("slowest allowed speed 2 m/s meters 1.24818 veh/s (1.42336 at the "
                               "bottleneck) <= the dropped discharge 1.44"),
            std::string::npos)
      << at_min.reason;
  in.min_speed_mps = 0.0;
  const ControllabilityReport lifted = AnalyzeControllability(in);
  EXPECT_NEAR(lifted.best_meter_flow_veh_per_s, 0.9 * 1.32 + 0.3, 1e-12);
  EXPECT_NEAR(lifted.best_meter_speed_mps, 0.0, 1e-6);
  EXPECT_TRUE(lifted.controllable) << lifted.reason;
  // Bad step-4 values are named.
  for (auto [share, join, key] :
       {std::tuple<double, double, const char*>{0.0, 0.0, "through_share"},
        {1.5, 0.0, "through_share"},
        {1.0, -0.1, "joining_veh_per_s"},
        {1.0, 1.44, "joining_veh_per_s"}}) {
    ControllabilityInput bad = DefaultLike();
    bad.through_share = share;
    bad.joining_veh_per_s = join;
    try {
      AnalyzeControllability(bad);
      ADD_FAILURE() << key << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
}

}  // namespace
// Issue 26's guard: SiteGainBound is the computation AnalyzeControllability takes its
// bound from, so the two agree to the bit, and its sign is the guard's decision.
TEST(SiteGainBound, IsTheBoundOfAnalyzeControllability) {
  for (double margin : {0.0, 0.05, 0.15}) {
    for (double q_drop : {1.2, 1.44, 1.55, 1.6}) {
      ControllabilityInput in = DefaultLike();
      in.margin = margin;
      in.dropped_discharge_veh_per_s = q_drop;
      const SiteBound b = SiteGainBound(in);
      const ControllabilityReport r = AnalyzeControllability(in);
      EXPECT_EQ(b.best_meter_flow_veh_per_s, r.best_meter_flow_veh_per_s);
      EXPECT_EQ(b.rate_gain_veh_per_s, r.best_meter_flow_veh_per_s - q_drop);
      EXPECT_EQ(std::max(0.0, b.rate_gain_veh_per_s), r.rate_gain_bound_veh_per_s);
      // Positive exactly where the rate bound is (the demand is not part of the guard).
      EXPECT_EQ(b.positive(), r.rate_gain_bound_veh_per_s > 0.0) << margin << " " << q_drop;
    }
  }
}

TEST(SiteGainBound, SignedBelowTheMarginAndClosedByAPlatoonLock) {
  // The four-lane weave of issue 26: a 3.9% drop under a 5% margin costs 1.1% of q_drop.
  ControllabilityInput in = DefaultLike();
  in.metered_capacity_veh_per_s = 1.46934;
  in.dropped_discharge_veh_per_s = 1.41244;
  const SiteBound b = SiteGainBound(in);
  EXPECT_NEAR(b.rate_gain_veh_per_s, 0.95 * 1.46934 - 1.41244, 1e-12);
  EXPECT_LT(b.rate_gain_pct, -1.0);
  EXPECT_FALSE(b.positive());
  // A positive bound, and the one-lane lock that overrides it.
  in = DefaultLike();
  EXPECT_TRUE(SiteGainBound(in).positive());
  in.platoon_locks = true;
  const SiteBound locked = SiteGainBound(in);
  EXPECT_GT(locked.rate_gain_veh_per_s, 0.0);
  EXPECT_FALSE(locked.positive());
  // The lock is the guard's: AnalyzeControllability's report is unchanged by it.
  EXPECT_TRUE(AnalyzeControllability(in).controllable);
}

TEST(SiteGainBound, NeedsNoDemandButChecksTheSite) {
  ControllabilityInput in = DefaultLike();
  in.demand = nullptr;
  in.duration_s = 0.0;
  EXPECT_NO_THROW(SiteGainBound(in));
  in.dropped_discharge_veh_per_s = 2.0;  // above q_cap
  EXPECT_THROW(SiteGainBound(in), InputError);
}

}  // namespace vsl::design
