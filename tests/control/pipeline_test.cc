#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "src/design/kernel_smoothing.h"
#include "src/model/dynamic_zone.h"
#include "src/util/input_error.h"
#include "tests/control/test_planner.h"

namespace vsl::control {
namespace {

using ::testing::HasSubstr;

constexpr double kT0 = 1700000000.0;

// A BufferPolicy that counts forward calls and returns a fixed rho_b (or a bad value).
class FakePolicy : public BufferPolicy {
 public:
  explicit FakePolicy(double rho_b, std::vector<double> off = {-1000.0, -500.0, 0.0, 500.0})
      : rho_b_(rho_b), off_(std::move(off)) {}
  const std::vector<double>& obs_positions_m() const override { return off_; }
  double rho_b_min() const override { return 0.05; }
  double rho_b_max() const override { return 0.35; }
  void Query(const float* obs, std::size_t batch, double* rho_b) override {
    ++calls;
    rows += batch;
    last_obs.assign(obs, obs + batch * off_.size());
    for (std::size_t i = 0; i < batch; ++i) rho_b[i] = rho_b_;
    CheckPolicyOutputs(rho_b, batch, rho_b_min(), rho_b_max(), "fake");
  }
  std::string Describe() const override { return "fake"; }
  double rho_b_;
  int calls = 0;
  std::size_t rows = 0;
  std::vector<float> last_obs;

 private:
  std::vector<double> off_;
};

ControlOptions Corridor() {
  ControlOptions o;
  o.start_m = 0.0;
  o.end_m = 15000.0;
  o.grid_step_m = 100.0;
  o.lane_nums = {1, 2, 3};
  o.design.queue_density_veh_per_m = 0.16;
  o.max_snapshot_age_s = 300.0;
  o.locate.identify_on = IdentifyOn::kFused;  // the earlier planner: the fused knots
  return o;
}

// Segments every 500 m (centres 250, 750, ...): speed `queue` on [q0, q1], free elsewhere.
TseSnapshot Snapshot(double t, double q0, double q1, double queue = 6.0, double free = 28.0) {
  TseSnapshot s;
  s.time_s = t;
  s.source = "test";
  for (double x = 250.0; x < 15000.0; x += 500.0) {
    s.position_m.push_back(x);
    s.speed_mps.push_back(x >= q0 && x <= q1 ? queue : free);
  }
  return s;
}

TEST(SpeedPlannerTest, StandingBottleneckSlowsAvsUpstreamWithBoundedDeceleration) {
  const ControlOptions o = Corridor();
  // rho_b below the density at the frontier (0.173 veh/m: the speed there is the mean of
  // 6 and 28 m/s), so the design builds a buffer (buffer_design.h step 2).
  auto policy = std::make_shared<FakePolicy>(0.12);
  TestPlanner sp(o, policy);
  // Queue segments 8250 and 8750 (6 m/s), free from 9250: frontier at 9000 in every update.
  sp.AddHistory(Snapshot(kT0, 8000, 9000));
  sp.AddHistory(Snapshot(kT0 + 60, 8000, 9000));
  EXPECT_EQ(policy->calls, 0);
  const Plan plan = sp.Update(Snapshot(kT0 + 120, 8000, 9000), {}, kT0 + 150);
  EXPECT_EQ(policy->calls, 1);  // one batched forward call ...
  EXPECT_EQ(policy->rows, 3u);  // ... with one row per lane
  EXPECT_EQ(plan.policy_queries, 1u);
  EXPECT_DOUBLE_EQ(plan.published_at, kT0 + 150);
  EXPECT_DOUBLE_EQ(plan.tse_time_s, kT0 + 120);
  ASSERT_EQ(plan.lanes.size(), 3u);
  const std::vector<double>& x = plan.grid_x;
  ASSERT_EQ(x.size(), 151u);
  for (const LanePlan& L : plan.lanes) {
    ASSERT_TRUE(L.bottleneck.standing_bottleneck_m.has_value());
    const double x_bn = *L.bottleneck.standing_bottleneck_m;
    EXPECT_NEAR(x_bn, 9000.0, 1e-9);
    EXPECT_TRUE(L.policy_queried);
    EXPECT_DOUBLE_EQ(L.rho_b_veh_per_m, 0.12);
    ASSERT_TRUE(L.design.has_buffer()) << design::DesignStatusName(L.design.status);
    EXPECT_EQ(L.design.status, design::DesignStatus::kConverged);
    EXPECT_DOUBLE_EQ(L.design.buffer_speed_mps, o.design.fd.Speed(0.12));
    EXPECT_LT(L.design.buffer_start_m, x_bn);
    EXPECT_LT(L.design.decel_start_m, L.design.buffer_start_m);
    // Observation = smoothed speed of the fused profile at x_bn + offset.
    design::SpeedProfile raw(Snapshot(0, 8000, 9000).position_m, Snapshot(0, 8000, 9000).speed_mps);
    const std::vector<double> off = policy->obs_positions_m();
    for (std::size_t j = 0; j < off.size(); ++j)
      EXPECT_NEAR(L.obs_mps[j], design::SmoothSpeedAt(o.smoothing, raw, x_bn + off[j]), 1e-12);

    bool slowed = false;
    for (std::size_t i = 0; i < x.size(); ++i) {
      EXPECT_LE(L.target_mps[i], L.smoothed_mps[i]) << "x = " << x[i];
      if (x[i] < x_bn && L.target_mps[i] < L.smoothed_mps[i] - 1.0) slowed = true;
      if (x[i] > x_bn) {
        EXPECT_EQ(L.target_mps[i], L.smoothed_mps[i]) << "x = " << x[i];
      }
      // Gap rule: 2 in the buffer, 1 in the deceleration area, 0 elsewhere.
      const int want = x[i] >= L.design.buffer_start_m && x[i] <= x_bn                    ? 2
                       : x[i] >= L.design.decel_start_m && x[i] < L.design.buffer_start_m ? 1
                                                                                          : 0;
      EXPECT_EQ(L.max_headway[i], want) << "x = " << x[i];
    }
    EXPECT_TRUE(slowed);
    // Kinematic deceleration going downstream never exceeds a_d anywhere upstream of the
    // bottleneck: free flow, the deceleration ramp, and the buffer, also where the smoothed
    // TSE itself drops into the queue (the design's backward sweep caps it there).
    bool ramp_seen = false;
    for (std::size_t i = 0; i + 1 < x.size() && x[i + 1] <= x_bn; ++i) {
      const double u0 = L.target_mps[i], u1 = L.target_mps[i + 1];
      if (x[i] >= L.design.decel_start_m && x[i + 1] <= L.design.buffer_start_m &&
          u1 < L.smoothed_mps[i + 1])
        ramp_seen = true;
      EXPECT_LE((u0 * u0 - u1 * u1) / (2.0 * (x[i + 1] - x[i])), o.design.decel_mps2 + 1e-9)
          << "between x = " << x[i] << " and " << x[i + 1];
    }
    EXPECT_TRUE(ramp_seen);
  }
}

TEST(SpeedPlannerTest, FreeFlowGivesTheSmoothedProfileExactly) {
  auto policy = std::make_shared<FakePolicy>(0.2);
  TestPlanner sp(Corridor(), policy);
  // Varying but uncongested speeds (no frontier).
  auto snap = [](double t) {
    TseSnapshot s = Snapshot(t, 0, 0);
    for (std::size_t j = 0; j < s.speed_mps.size(); ++j) s.speed_mps[j] = 24.0 + (j % 5);
    return s;
  };
  sp.AddHistory(snap(kT0));
  sp.AddHistory(snap(kT0 + 60));
  const Plan plan = sp.Update(snap(kT0 + 120), {}, kT0 + 120);
  EXPECT_EQ(policy->calls, 0);
  for (const LanePlan& L : plan.lanes) {
    EXPECT_FALSE(L.bottleneck.standing_bottleneck_m.has_value());
    EXPECT_FALSE(L.policy_queried);
    EXPECT_EQ(L.design.status, design::DesignStatus::kNoBottleneck);
    EXPECT_EQ(L.target_mps, L.smoothed_mps);
    EXPECT_EQ(L.fused_mps, L.raw_mps);
    for (int g : L.max_headway) EXPECT_EQ(g, 0);
  }
}

TEST(SpeedPlannerTest, ShockwaveIsNotTreatedAsStandingBottleneck) {
  auto policy = std::make_shared<FakePolicy>(0.2);
  TestPlanner sp(Corridor(), policy);
  // Queue head moves upstream 500 m per minute: frontier at 9000, 8500, 8000.
  sp.AddHistory(Snapshot(kT0, 7000, 9000));
  sp.AddHistory(Snapshot(kT0 + 60, 6500, 8500));
  const Plan plan = sp.Update(Snapshot(kT0 + 120, 6000, 8000), {}, kT0 + 120);
  EXPECT_EQ(policy->calls, 0);
  EXPECT_EQ(plan.policy_queries, 0u);
  for (const LanePlan& L : plan.lanes) {
    EXPECT_FALSE(L.bottleneck.standing_bottleneck_m.has_value());
    ASSERT_EQ(L.bottleneck.frontiers.size(), 1u);
    EXPECT_EQ(L.bottleneck.frontiers[0].type, design::FrontierType::kShockwave);
    EXPECT_LT(L.bottleneck.frontiers[0].speed_mps, 0.0);
    EXPECT_EQ(L.target_mps, L.smoothed_mps);
  }
}

TEST(SpeedPlannerTest, YoungFrontierIsNotStandingYet) {
  auto policy = std::make_shared<FakePolicy>(0.2);
  TestPlanner sp(Corridor(), policy);
  const Plan plan = sp.Update(Snapshot(kT0, 8000, 9000), {}, kT0);
  EXPECT_EQ(policy->calls, 0);
  EXPECT_EQ(plan.lanes[0].bottleneck.frontiers.at(0).type, design::FrontierType::kTransient);
}

TEST(SpeedPlannerTest, FailedUpdateLeavesHistoryUntouched) {
  auto policy = std::make_shared<FakePolicy>(0.2);
  TestPlanner sp(Corridor(), policy);
  sp.AddHistory(Snapshot(kT0, 8000, 9000));
  sp.AddHistory(Snapshot(kT0 + 60, 8000, 9000));
  policy->rho_b_ = std::nan("");  // the next query fails the output check
  try {
    sp.Update(Snapshot(kT0 + 120, 8000, 9000), {}, kT0 + 120);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("not finite"));
  }
  EXPECT_EQ(sp.updates(), 0u);
  EXPECT_DOUBLE_EQ(*sp.last_time_s(), kT0 + 60);
  policy->rho_b_ = 0.5;  // above rho_b_max
  EXPECT_THROW(sp.Update(Snapshot(kT0 + 120, 8000, 9000), {}, kT0 + 120), InputError);
  policy->rho_b_ = 0.2;
  // Same snapshot again: accepted (time not consumed) and still standing after K updates.
  const Plan plan = sp.Update(Snapshot(kT0 + 120, 8000, 9000), {}, kT0 + 120);
  EXPECT_TRUE(plan.lanes[0].policy_queried);
  EXPECT_EQ(plan.lanes[0].bottleneck.frontiers.at(0).age_updates, 3);
}

TEST(SpeedPlannerTest, RejectsStaleOutOfOrderAndInvalidSnapshots) {
  auto policy = std::make_shared<FakePolicy>(0.2);
  TestPlanner sp(Corridor(), policy);
  try {
    sp.Update(Snapshot(kT0, 8000, 9000), {}, kT0 + 301);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("stale"));
    EXPECT_THAT(e.what(), HasSubstr("max_snapshot_age_s"));
  }
  sp.Update(Snapshot(kT0, 8000, 9000), {}, kT0 + 300);
  EXPECT_THROW(sp.Update(Snapshot(kT0, 8000, 9000), {}, kT0), InputError);  // not later
  TseSnapshot bad = Snapshot(kT0 + 60, 8000, 9000);
  bad.speed_mps[3] = std::nan("");
  EXPECT_THROW(sp.Update(bad, {}, kT0 + 60), InputError);
  bad = Snapshot(kT0 + 60, 8000, 9000);
  bad.speed_mps[3] = 100.0;  // > max_speed_mps
  EXPECT_THROW(sp.Update(bad, {}, kT0 + 60), InputError);
  bad = Snapshot(kT0 + 60, 8000, 9000);
  std::swap(bad.position_m[2], bad.position_m[3]);
  EXPECT_THROW(sp.Update(bad, {}, kT0 + 60), InputError);
  EXPECT_EQ(sp.updates(), 1u);
}

TEST(SpeedPlannerTest, PolicyIncompatibleWithCorridorIsRejected) {
  ControlOptions o = Corridor();
  o.end_m = 5000.0;
  auto far = std::make_shared<FakePolicy>(0.2, std::vector<double>{-6000.0, 0.0});
  try {
    TestPlanner sp(o, far);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("obs_positions_m[0] = -6000"));
  }
  auto unsorted = std::make_shared<FakePolicy>(0.2, std::vector<double>{0.0, -500.0});
  EXPECT_THROW(TestPlanner(o, unsorted), InputError);
}

TEST(SpeedPlannerTest, ObservationPointsOutsideTheCorridorAreClampedAndCounted) {
  ControlOptions o = Corridor();
  auto policy = std::make_shared<FakePolicy>(0.2, std::vector<double>{-9500.0, 0.0, 6500.0});
  TestPlanner sp(o, policy);
  for (int k = 0; k < 2; ++k) sp.AddHistory(Snapshot(kT0 + 60 * k, 8000, 9000));
  const Plan plan = sp.Update(Snapshot(kT0 + 120, 8000, 9000), {}, kT0 + 120);
  ASSERT_TRUE(plan.lanes[0].policy_queried);
  EXPECT_EQ(plan.lanes[0].obs_outside_corridor, 2u);
}

// ---------------------------------------------------------------------------------------
// Known recurrent bottlenecks (bottleneck.known_m) and identified ones.

// The default corridor's units: 4 lanes lumped, Greenshields 30 m/s, 0.32 veh/m; a preventive
// buffer for a zone of metered capacity 1.69 veh/s at alpha = 0.75.
ControlOptions PreventiveCorridor() {
  ControlOptions o;
  o.start_m = 0.0;
  o.end_m = 10000.0;
  o.grid_step_m = 100.0;
  o.lane_nums = {1};
  o.design.mode = design::BufferMode::kPreventive;
  o.design.fd.gamma_mps = 30.0;
  o.design.fd.rho_max_veh_per_m = 0.32;
  o.design.queue_density_veh_per_m = 0.12;
  o.design.metered_capacity_veh_per_s = 1.69;
  o.design.law.alpha = 0.75;
  o.design.max_buffer_length_m = 8000.0;
  o.design.hold_time_s = 1800.0;
  o.max_snapshot_age_s = 300.0;
  return o;
}

// Free flow at density rho everywhere (speed V(rho) of the corridor's FD): no frontier.
TseSnapshot FreeFlow(double t, double rho) {
  TseSnapshot s;
  s.time_s = t;
  s.source = "test";
  for (double x = 200.0; x < 10000.0; x += 400.0) {
    s.position_m.push_back(x);
    s.speed_mps.push_back(30.0 * (1.0 - rho / 0.32));
  }
  return s;
}

TEST(KnownBottleneck, PreventiveBufferBeforeBreakdownAndThePolicyIsQueried) {
  ControlOptions o = PreventiveCorridor();
  o.locate.known_m = {8600.0};
  auto policy = std::make_shared<FakePolicy>(0.26);
  TestPlanner sp(o, policy);
  // A rising approach: 0.09 veh/m (21.6 m/s) is above the metered flow's free density
  // (0.0676 veh/m) but far from any queue (no segment below 17.88 m/s).
  const Plan plan = sp.Update(FreeFlow(kT0, 0.09), {}, kT0 + 60);
  const LanePlan& L = plan.lanes[0];
  EXPECT_TRUE(L.bottleneck.frontiers.empty());
  EXPECT_FALSE(L.bottleneck.standing_bottleneck_m.has_value());
  ASSERT_EQ(L.sites.size(), 1u);
  EXPECT_TRUE(L.sites[0].known);
  EXPECT_DOUBLE_EQ(L.sites[0].x_m, 8600.0);
  EXPECT_EQ(policy->calls, 1);
  EXPECT_EQ(plan.policy_queries, 1u);
  EXPECT_TRUE(L.policy_queried);
  EXPECT_DOUBLE_EQ(L.rho_b_veh_per_m, 0.26);
  ASSERT_TRUE(L.design.has_buffer()) << design::DesignStatusName(L.design.status);
  EXPECT_GT(L.design.excess_veh, o.design.min_excess_veh);
  EXPECT_DOUBLE_EQ(L.design.x_bn_m, 8600.0);
  bool slowed = false;
  for (std::size_t i = 0; i < plan.grid_x.size(); ++i)
    if (plan.grid_x[i] < 8600.0 && L.target_mps[i] < L.smoothed_mps[i] - 1.0) slowed = true;
  EXPECT_TRUE(slowed);
  // Light traffic: the same known site, the policy still asked, no buffer (P3).
  const Plan light = sp.Update(FreeFlow(kT0 + 60, 0.04), {}, kT0 + 120);
  ASSERT_EQ(light.lanes[0].sites.size(), 1u);
  EXPECT_EQ(light.lanes[0].design.status, design::DesignStatus::kNoExcess);
  EXPECT_EQ(light.lanes[0].target_mps, light.lanes[0].smoothed_mps);
}

TEST(KnownBottleneck, WithoutAKnownSiteTheSameTrafficGetsNoBuffer) {
  // Today's planner (identification only): no queue, no site, no query.
  auto policy = std::make_shared<FakePolicy>(0.26);
  TestPlanner sp(PreventiveCorridor(), policy);
  const Plan plan = sp.Update(FreeFlow(kT0, 0.09), {}, kT0 + 60);
  EXPECT_TRUE(plan.lanes[0].sites.empty());
  EXPECT_EQ(policy->calls, 0);
  EXPECT_EQ(plan.lanes[0].target_mps, plan.lanes[0].smoothed_mps);
}

// Segments every 400 m from 200 m: 6 m/s on [q0, q1], 28 m/s elsewhere.
TseSnapshot Queue400(double t, double q0, double q1) {
  TseSnapshot s = FreeFlow(t, 0.0);
  for (std::size_t j = 0; j < s.position_m.size(); ++j)
    s.speed_mps[j] = s.position_m[j] >= q0 && s.position_m[j] <= q1 ? 6.0 : 28.0;
  return s;
}

TEST(KnownBottleneck, IdentificationStillFindsAnUnknownStandingBottleneck) {
  ControlOptions o = PreventiveCorridor();
  o.locate.known_m = {3000.0};  // a known head far from the queue below
  auto policy = std::make_shared<FakePolicy>(0.26, std::vector<double>{-1000.0, 0.0});
  TestPlanner sp(o, policy);
  // Queue segments 7400..8600 (6 m/s): frontier between 8600 and 9000, every update.
  sp.AddHistory(Queue400(kT0, 7300, 8700));
  sp.AddHistory(Queue400(kT0 + 60, 7300, 8700));
  const Plan plan = sp.Update(Queue400(kT0 + 120, 7300, 8700), {}, kT0 + 120);
  const LanePlan& L = plan.lanes[0];
  ASSERT_EQ(L.sites.size(), 2u);
  EXPECT_TRUE(L.sites[0].known);
  EXPECT_DOUBLE_EQ(L.sites[0].x_m, 3000.0);
  EXPECT_FALSE(L.sites[1].known);
  EXPECT_NEAR(L.sites[1].x_m, 8800.0, 1e-9);
  EXPECT_EQ(policy->calls, 1);  // one batched call ...
  EXPECT_EQ(policy->rows, 2u);  // ... with a row per site
  // The lane's target is the minimum of the two designs; the primary (downstream) site's
  // design is the lane's summary.
  EXPECT_DOUBLE_EQ(L.design.x_bn_m, L.sites[1].x_m);
  for (std::size_t i = 0; i < plan.grid_x.size(); ++i)
    EXPECT_LE(L.target_mps[i], L.smoothed_mps[i]);
}

TEST(KnownBottleneck, AnIdentifiedHeadNearAKnownOneIsThatSite) {
  ControlOptions o = PreventiveCorridor();
  o.locate.known_m = {8000.0};  // 800 m upstream of the identified head (known_match_m 1500)
  auto policy = std::make_shared<FakePolicy>(0.26, std::vector<double>{-1000.0, 0.0});
  TestPlanner sp(o, policy);
  for (int k = 0; k < 2; ++k) sp.AddHistory(Queue400(kT0 + 60 * k, 7300, 8700));
  const Plan plan = sp.Update(Queue400(kT0 + 120, 7300, 8700), {}, kT0 + 120);
  ASSERT_TRUE(plan.lanes[0].bottleneck.standing_bottleneck_m.has_value());
  ASSERT_EQ(plan.lanes[0].sites.size(), 1u);
  EXPECT_TRUE(plan.lanes[0].sites[0].known);
  EXPECT_DOUBLE_EQ(plan.lanes[0].sites[0].x_m, 8000.0);
  // identify = false: a known site only, whatever the tracker finds.
  o.locate.known_m = {};
  o.locate.identify = false;
  TestPlanner off(o, policy);
  for (int k = 0; k < 2; ++k) off.AddHistory(Queue400(kT0 + 60 * k, 7300, 8700));
  const Plan none = off.Update(Queue400(kT0 + 120, 7300, 8700), {}, kT0 + 120);
  EXPECT_TRUE(none.lanes[0].bottleneck.standing_bottleneck_m.has_value());
  EXPECT_TRUE(none.lanes[0].sites.empty());
}

TEST(KnownBottleneck, FrontierSpacingFindsAQueueHeadThatFusionSmears) {
  // AVs leaving the queue accelerate over 300 m: their pings put 50 m fused cells at 9, 14,
  // 19, 24 m/s between the queue (6 m/s) and free flow (28 m/s). No adjacent pair of fused
  // knots rises by the PeMS differential (8.94 m/s), but the profile rises by 22 m/s over
  // one 400 m spacing, as a detector pair would see it.
  ControlOptions o = PreventiveCorridor();
  std::vector<Ping> pings;
  const double xs[] = {8825, 8875, 8925, 8975, 9025, 9075, 9125, 9175, 9225, 9275};
  const double vs[] = {6, 6, 9, 11, 14, 17, 19, 22, 24, 28};
  for (int k = 0; k < 10; ++k)
    pings.push_back({"av" + std::to_string(k), kT0 + 100.0, xs[k], 1, vs[k]});
  auto run = [&](double spacing, IdentifyOn on = IdentifyOn::kFused) {
    o.locate.frontier_spacing_m = spacing;
    o.locate.identify_on = on;
    ControlPipeline p(o, TargetMode::kDesign, {0.0});
    Plan plan;
    for (int k = 0; k < 3; ++k) {
      std::vector<Ping> pk = pings;
      for (Ping& g : pk) g.time_s += 60.0 * k;
      p.Observe(Queue400(kT0 + 60.0 * k, 7300, 9000), pk, kT0 + 60.0 * k + 110.0, &plan);
    }
    return plan.lanes[0].bottleneck.standing_bottleneck_m;
  };
  EXPECT_FALSE(run(0.0).has_value());
  const std::optional<double> found = run(400.0);
  ASSERT_TRUE(found.has_value());
  EXPECT_NEAR(*found, 9200.0, 400.0);
  // The default: the segment profile, whatever the pings do to the fused one.
  const std::optional<double> seg = run(0.0, IdentifyOn::kSegments);
  ASSERT_TRUE(seg.has_value());
  EXPECT_NEAR(*seg, 9200.0, 1e-9);
}

TEST(KnownBottleneck, ObserveThenDesignEqualsUpdate) {
  // The env's two calls (Observe at a step's end, Design with the action at the next
  // step's start) give the deployed Update's plan bit for bit.
  ControlOptions o = PreventiveCorridor();
  o.locate.known_m = {8600.0};
  auto policy = std::make_shared<FakePolicy>(0.21);
  ControlPipeline a(o, TargetMode::kDesign, policy->obs_positions_m());
  ControlPipeline b(o, TargetMode::kDesign, policy->obs_positions_m());
  std::vector<Ping> pings = {{"7", kT0 + 30, 5000.0, 1, 12.0}, {"7", kT0 + 45, 5200.0, 1, 13.0}};
  const Plan pa = a.Update(FreeFlow(kT0, 0.1), pings, kT0 + 60, policy.get());
  Plan pb;
  b.Observe(FreeFlow(kT0, 0.1), pings, kT0 + 60, &pb);
  std::vector<float> obs;
  b.SiteObservations(pb, &obs);
  ASSERT_EQ(obs.size(), policy->obs_positions_m().size());
  for (std::size_t j = 0; j < obs.size(); ++j) EXPECT_EQ(obs[j], policy->last_obs[j]);
  const double rho = 0.21;
  b.Design(&rho, 1, &pb);
  EXPECT_EQ(pa.lanes[0].target_mps, pb.lanes[0].target_mps);
  EXPECT_EQ(pa.lanes[0].max_headway, pb.lanes[0].max_headway);
  EXPECT_EQ(pa.lanes[0].fused_mps, pb.lanes[0].fused_mps);
}

TEST(KnownBottleneck, StateRestoreReplaysAnObserveExactly) {
  ControlOptions o = PreventiveCorridor();
  ControlPipeline p(o, TargetMode::kDesign, {0.0});
  for (int k = 0; k < 2; ++k) p.AddHistory(Queue400(kT0 + 60 * k, 7300, 8700));
  const ControlPipeline::State before = p.state();
  Plan first, again;
  p.Observe(Queue400(kT0 + 120, 7300, 8700), {}, kT0 + 120, &first);
  EXPECT_THROW(p.Observe(Queue400(kT0 + 120, 7300, 8700), {}, kT0 + 120, &again), InputError);
  p.Restore(before);
  p.Observe(Queue400(kT0 + 120, 7300, 8700), {}, kT0 + 120, &again);
  ASSERT_EQ(first.lanes[0].sites.size(), again.lanes[0].sites.size());
  EXPECT_EQ(first.lanes[0].sites[0].x_m, again.lanes[0].sites[0].x_m);
  EXPECT_EQ(first.lanes[0].smoothed_mps, again.lanes[0].smoothed_mps);
}

// Gradual switch-on (buffer.switch_on_s, issue 16): the floor of u_b falls from gamma to
// min_target_speed_mps over switch_on_s after the lane's first buffer; off again resets it.
TEST(KnownBottleneck, BufferSwitchesOnGraduallyAndResetsWhenOff) {
  ControlOptions o = PreventiveCorridor();
  o.locate.known_m = {8600.0};
  o.design.switch_on_s = 240.0;
  auto policy = std::make_shared<FakePolicy>(0.26);  // V(0.26) = 5.6 m/s
  TestPlanner sp(o, policy);
  ControlOptions at_once = PreventiveCorridor();
  at_once.locate.known_m = {8600.0};
  TestPlanner ref(at_once, policy);
  const double g = 30.0, w_min = o.design.min_target_speed_mps;
  std::vector<double> u_b;
  for (int k = 0; k < 6; ++k) {
    const double t = kT0 + 60.0 * k;
    const Plan p = sp.Update(FreeFlow(t, 0.09), {}, t + 60.0);
    const Plan r = ref.Update(FreeFlow(t, 0.09), {}, t + 60.0);
    ASSERT_TRUE(p.lanes[0].design.has_buffer()) << k;
    const double floor = std::max(w_min, g - std::min(1.0, 60.0 * k / 240.0) * (g - w_min));
    EXPECT_NEAR(p.lanes[0].design.buffer_speed_mps,
                std::max(floor, r.lanes[0].design.buffer_speed_mps), 1e-12)
        << k;
    u_b.push_back(p.lanes[0].design.buffer_speed_mps);
    for (std::size_t i = 0; i < p.grid_x.size(); ++i)
      EXPECT_GE(p.lanes[0].target_mps[i], r.lanes[0].target_mps[i]) << k;
    if (k == 0) {
      EXPECT_EQ(p.lanes[0].target_mps, p.lanes[0].smoothed_mps);  // not yet slowed
    }
    if (k >= 4) {
      EXPECT_EQ(p.lanes[0].target_mps, r.lanes[0].target_mps);  // fully on
    }
  }
  for (std::size_t k = 1; k < u_b.size(); ++k) EXPECT_LE(u_b[k], u_b[k - 1]);
  EXPECT_LT(u_b[4], u_b[1]);
  // The saved state carries the clock: a restored pipeline designs the same.
  const ControlPipeline::State mid = sp.pipeline().state();
  const Plan a = sp.Update(FreeFlow(kT0 + 360, 0.09), {}, kT0 + 420);
  sp.pipeline().Restore(mid);
  const Plan b = sp.Update(FreeFlow(kT0 + 360, 0.09), {}, kT0 + 420);
  EXPECT_EQ(a.lanes[0].target_mps, b.lanes[0].target_mps);
  // Light traffic turns the buffer off; the next buffer starts from gamma again.
  const Plan off = sp.Update(FreeFlow(kT0 + 420, 0.04), {}, kT0 + 480);
  EXPECT_FALSE(off.lanes[0].design.has_buffer());
  const Plan again = sp.Update(FreeFlow(kT0 + 480, 0.09), {}, kT0 + 540);
  ASSERT_TRUE(again.lanes[0].design.has_buffer());
  EXPECT_EQ(again.lanes[0].target_mps, again.lanes[0].smoothed_mps);
}

// ---------------------------------------------------------------------------------------
// Issue 26: "off" as an action and the guard.

// PreventiveCorridor with the known site 8600 m and the guard on, the zone's dropped
// discharge q_drop (q_best = 0.95 x 1.69 = 1.6055 veh/s here).
ControlOptions Guarded(double q_drop) {
  ControlOptions o = PreventiveCorridor();
  o.locate.known_m = {8600.0};
  o.guard.enabled = true;
  o.guard.site = design::SiteControllability(o.design, q_drop);
  return o;
}

TEST(Guard, ANegativeBoundGetsNoBufferAPositiveOneDoes) {
  auto policy = std::make_shared<FakePolicy>(0.26);
  TestPlanner closed(Guarded(1.65), policy);  // q_best - q_drop = -0.0445 veh/s
  const Plan c = closed.Update(FreeFlow(kT0, 0.09), {}, kT0 + 60);
  const LanePlan& L = c.lanes[0];
  ASSERT_TRUE(c.guard.has_value());
  EXPECT_LT(c.guard->rate_gain_veh_per_s, 0.0);
  ASSERT_EQ(L.sites.size(), 1u);
  EXPECT_FALSE(L.sites[0].guard_open);
  EXPECT_FALSE(L.guard_open);
  EXPECT_TRUE(L.policy_queried);  // still asked: the env's rows and the planner's agree
  EXPECT_EQ(policy->calls, 1);
  EXPECT_DOUBLE_EQ(L.rho_b_veh_per_m, 0.26);
  EXPECT_EQ(L.design.status, design::DesignStatus::kGuardClosed);
  EXPECT_STREQ(design::DesignStatusName(L.design.status), "guard_closed");
  EXPECT_FALSE(L.design.has_buffer());
  EXPECT_EQ(L.target_mps, L.smoothed_mps);  // exactly the smoothed TSE
  EXPECT_EQ(L.max_headway, std::vector<int>(L.max_headway.size(), 0));

  TestPlanner open(Guarded(1.5), std::make_shared<FakePolicy>(0.26));
  const Plan p = open.Update(FreeFlow(kT0, 0.09), {}, kT0 + 60);
  ASSERT_TRUE(p.guard.has_value());
  EXPECT_GT(p.guard->rate_gain_veh_per_s, 0.0);
  EXPECT_TRUE(p.lanes[0].guard_open);
  EXPECT_TRUE(p.lanes[0].sites[0].guard_open);
  EXPECT_TRUE(p.lanes[0].design.has_buffer());
  // The open guard changes nothing: the plan of the same traffic without it, bit for bit.
  ControlOptions plain = Guarded(1.5);
  plain.guard.enabled = false;
  TestPlanner none(plain, std::make_shared<FakePolicy>(0.26));
  const Plan q = none.Update(FreeFlow(kT0, 0.09), {}, kT0 + 60);
  EXPECT_FALSE(q.guard.has_value());
  EXPECT_EQ(q.lanes[0].target_mps, p.lanes[0].target_mps);
  EXPECT_EQ(q.lanes[0].max_headway, p.lanes[0].max_headway);
}

TEST(Guard, IsTheBoundVslAnalyzeComputes) {
  for (double q_drop : {1.3, 1.5, 1.6055, 1.65}) {
    const ControlOptions o = Guarded(q_drop);
    ControlPipeline pipe(o, TargetMode::kDesign, {0.0});
    ASSERT_TRUE(pipe.guard().has_value());
    // AnalyzeControllability (vsl analyze) on the same site parameters and any demand.
    design::ControllabilityInput in = o.guard.site;
    in.demand = [](double) { return 2.0; };
    in.duration_s = 3600.0;
    const design::ControllabilityReport r = design::AnalyzeControllability(in);
    EXPECT_EQ(pipe.guard()->best_meter_flow_veh_per_s, r.best_meter_flow_veh_per_s);
    EXPECT_EQ(pipe.guard()->rate_gain_veh_per_s, r.best_meter_flow_veh_per_s - q_drop);
    EXPECT_EQ(pipe.guard()->positive(), r.rate_gain_bound_veh_per_s > 0.0) << q_drop;
  }
}

TEST(Guard, BadSiteParametersAreRefusedNamingTheGuard) {
  ControlOptions o = Guarded(1.5);
  o.guard.site.dropped_discharge_veh_per_s = 2.0;  // above q_cap
  try {
    ControlPipeline pipe(o, TargetMode::kDesign, {0.0});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("guard.enabled"));
    EXPECT_THAT(e.what(), HasSubstr("dropped_discharge_veh_per_s"));
  }
}

TEST(OffAction, DesignsTheSmoothedProfileAtEverySite) {
  ControlOptions o = PreventiveCorridor();
  o.locate.known_m = {8600.0};
  ControlPipeline pipe(o, TargetMode::kDesign, {-1000.0, 0.0});
  Plan plan;
  pipe.Observe(FreeFlow(kT0, 0.09), {}, kT0 + 60, &plan);
  ASSERT_EQ(plan.sites(), 1u);
  Plan buffered = plan;
  const double on = 0.26;
  pipe.Design(&on, 1, &buffered);
  ASSERT_TRUE(buffered.lanes[0].design.has_buffer());
  const double off = RhoBOfAction(0.36, 0.35);  // an action in the "off" band
  ASSERT_EQ(off, 0.0);
  pipe.Design(&off, 1, &plan);
  const LanePlan& L = plan.lanes[0];
  EXPECT_EQ(L.design.status, design::DesignStatus::kOff);
  EXPECT_TRUE(L.guard_open);
  EXPECT_EQ(L.target_mps, L.smoothed_mps);
  EXPECT_EQ(L.max_headway, std::vector<int>(L.max_headway.size(), 0));
}

TEST(GuardKeys, ParseAndBadInputNameTheKeyAndLine) {
  const std::string base =
      "[planner]\nstart_m = 0.0\nend_m = 10000.0\nlanes = 1\n"
      "[buffer]\nmode = \"preventive\"\nmetered_capacity_veh_per_s = 1.69\n";
  // Off by default in a planner config: [analysis] is then an unknown table.
  io::Config c = io::Config::FromString(base, "p.toml");
  EXPECT_FALSE(ParseControlOptions(c).guard.enabled);
  io::Config g = io::Config::FromString(
      base + "[guard]\nenabled = true\n[analysis]\ndropped_discharge_veh_per_s = 1.5\n", "p.toml");
  const ControlOptions on = ParseControlOptions(g);
  g.CheckAllKeysUsed();
  EXPECT_TRUE(on.guard.enabled);
  EXPECT_EQ(on.guard.site.dropped_discharge_veh_per_s, 1.5);
  EXPECT_EQ(on.guard.site.metered_capacity_veh_per_s, 1.69);
  EXPECT_THAT(ControlConfigError(base + "[guard]\nenabled = 3\n"),
              HasSubstr("p.toml:9: key 'guard.enabled'"));
  EXPECT_THAT(ControlConfigError(base + "[guard]\nenabled = true\n"), HasSubstr("[analysis]"));
  EXPECT_THAT(ControlConfigError(base + "[guard]\nenabled = true\n[analysis]\n"
                                        "dropped_discharge_veh_per_s = 1.8\n"),
              HasSubstr("p.toml:11: key 'analysis.dropped_discharge_veh_per_s'"));
  EXPECT_THAT(ControlConfigError(base + "[guard]\nenable = true\n"),
              HasSubstr("p.toml:9: key 'guard.enable': unknown key"));
}

// Issue 27, the density channel: where an AV with a gap drove, the design density is the
// density its gaps imply (and a policy that observes densities gets it); segments without
// AVs fall back to the FD of the fused speed, exactly as without the channel.
TEST(DensityChannel, GapsWhereAvsDroveAndTheFdElsewhere) {
  ControlOptions o = Corridor();
  o.lane_nums = {1};
  o.density_channel = true;
  o.vehicle_length_m = 5.0;
  std::vector<Ping> pings;
  for (int k = 0; k < 30; ++k) {
    Ping p;
    p.vehicle_id = "av";
    p.lane = 1;
    p.time_s = kT0 - 58.0 + 2.0 * k;
    p.position_m = 3000.0 + 20.0 * k;  // 3000 .. 3580 m
    p.speed_mps = 10.0;
    p.gap_m = 45.0;  // 1 / (45 + 5) = 0.02 veh/m, far below the FD's density at 10 m/s
    pings.push_back(p);
  }
  const TseSnapshot snap = Snapshot(kT0, 0, 0);
  ControlOptions plain = o;
  plain.density_channel = false;
  ControlPipeline with(o, TargetMode::kDesign, {-500.0, 0.0});
  ControlPipeline without(plain, TargetMode::kDesign, {-500.0, 0.0});
  Plan a, b;
  with.Observe(snap, pings, kT0, &a);
  without.Observe(snap, pings, kT0, &b);
  const LanePlan& L = a.lanes[0];
  const LanePlan& F = b.lanes[0];
  int gap_points = 0;
  for (std::size_t i = 0; i < a.grid_x.size(); ++i) {
    const double x = a.grid_x[i];
    if (x >= 3000.0 && x < 3600.0) {
      EXPECT_DOUBLE_EQ(L.density_veh_per_m[i], 0.02) << x;
      ++gap_points;
    } else if (x < 2950.0 || x > 3650.0) {
      EXPECT_EQ(L.density_veh_per_m[i], F.density_veh_per_m[i]) << x;  // the FD, bit for bit
    }
  }
  EXPECT_EQ(gap_points, 6);
  EXPECT_EQ(L.fused_mps, F.fused_mps);       // the speeds are the channel's other half, untouched
  EXPECT_GT(F.density_veh_per_m[32], 0.04);  // the FD at 10 m/s reads far more there
  // The density row of an observation: the densities at the offsets, linear on the grid.
  double rho[2];
  with.ObserveDensityAt(L, 3500.0, rho);
  EXPECT_DOUBLE_EQ(rho[0], 0.02);
  EXPECT_DOUBLE_EQ(rho[1], 0.02);
  with.ObserveDensityAt(L, 5050.0, rho);  // 4550 m and 5050 m: the FD, between grid points
  EXPECT_DOUBLE_EQ(rho[0], 0.5 * (F.density_veh_per_m[45] + F.density_veh_per_m[46]));
  EXPECT_DOUBLE_EQ(rho[1], 0.5 * (F.density_veh_per_m[50] + F.density_veh_per_m[51]));
}

}  // namespace
}  // namespace vsl::control

namespace vsl::control {
namespace {

// Issue 27 item 5 (session 11), the zone inputs: the pings inside the zone add to running
// least-squares sums once each, across updates; a policy that observes them gets q_cap_hat
// and rho_zone at the end of its row; without pings in the zone the estimate is the
// calibrated law's and the density the lane's estimate; a gap restarts the sums.
TEST(ZoneInputs, RunningSumsAcrossUpdatesAndTheFallback) {
  ControlOptions o = Corridor();
  o.lane_nums = {1};
  o.zone_inputs.enabled = true;
  o.zone_inputs.zone.start_m = 8600.0;
  o.zone_inputs.zone.end_m = 9200.0;
  o.zone_inputs.zone.speed_limit_mps = 30.0;
  o.zone_inputs.zone.dynamic = true;
  o.zone_inputs.zone.law.onset_density_veh_per_m = 0.03;
  o.zone_inputs.zone.law.full_density_veh_per_m = 0.16;
  o.zone_inputs.zone.law.congested_speed_limit_mps = 18.0;
  o.design.fd.rho_max_veh_per_m = 0.32;
  ControlPipeline pipe(o, TargetMode::kDesign, {-500.0, 0.0});
  const ZoneEstimator est(o.zone_inputs, 0.32);
  // A day of severity 1.08: every ping drives at its density's speed under that law.
  const model::DynamicZoneLaw day = model::ScaleZoneDrop(o.zone_inputs.zone.law, 30.0, 1.08);
  auto ping = [&](double t, double x, double k) {
    Ping p;
    p.vehicle_id = "av" + std::to_string(static_cast<int>(x));
    p.lane = 1;
    p.time_s = t;
    p.position_m = x;
    p.speed_mps = model::DynamicZoneSpeed(day, 30.0, k) * (1.0 - k / 0.32);
    p.gap_m = 1.0 / k - o.vehicle_length_m;  // lanes_per_profile 1
    return p;
  };
  Plan a;
  // Update 1: no ping in the zone (one upstream): the law's capacity, the lane's density.
  pipe.Observe(Snapshot(kT0, 0, 0), {ping(kT0 - 10.0, 5000.0, 0.08)}, kT0, &a);
  EXPECT_THAT(a.zone_note, HasSubstr("planner restart"));
  EXPECT_EQ(a.lanes[0].zone_pings, 0u);
  EXPECT_EQ(a.lanes[0].zone_severity, 1.0);
  EXPECT_EQ(a.lanes[0].zone_capacity_veh_per_s, est.Capacity(1.0));
  double rho[1];
  ControlPipeline probe(o, TargetMode::kDesign, {0.0});
  probe.ObserveDensityAt(a.lanes[0], 8900.0, rho);
  EXPECT_EQ(a.lanes[0].zone_density_veh_per_m, rho[0]);
  // Update 2: two pings in the zone, one of them at the previous now (already seen: skipped
  // unless it is new), one outside the window of the previous update.
  const std::vector<Ping> p2 = {ping(kT0, 8700.0, 0.1), ping(kT0 + 30.0, 9000.0, 0.12),
                                ping(kT0 + 40.0, 9300.0, 0.12)};
  pipe.Observe(Snapshot(kT0 + 60.0, 0, 0), p2, kT0 + 60.0, &a);
  EXPECT_TRUE(a.zone_note.empty());
  EXPECT_EQ(a.lanes[0].zone_pings, 1u);  // 8700 m at kT0 was the first update's (not in zone then)
  EXPECT_NEAR(a.lanes[0].zone_severity, 1.08, 1e-12);
  EXPECT_DOUBLE_EQ(a.lanes[0].zone_density_veh_per_m, 1.0 / (1.0 / 0.12));
  // The observation row ends with the two zone inputs.
  std::vector<float> rows;
  a.lanes[0].sites.emplace_back();
  a.lanes[0].sites.back().obs_mps = {25.0, 24.0};
  a.lanes[0].sites.back().obs_density = {0.05, 0.06};
  pipe.SiteObservations(a, &rows, true, true);
  ASSERT_EQ(rows.size(), 6u);
  EXPECT_EQ(rows[4], static_cast<float>(a.lanes[0].zone_capacity_veh_per_s));
  EXPECT_EQ(rows[5], static_cast<float>(a.lanes[0].zone_density_veh_per_m));
  EXPECT_LT(a.lanes[0].zone_capacity_veh_per_s, est.Capacity(1.0));  // a severe day
  // The state round trip keeps the sums; a failed Observe (stale snapshot) leaves them.
  const ControlPipeline::State s = pipe.state();
  EXPECT_EQ(s.zone_sums.size(), 1u);
  EXPECT_EQ(s.zone_sums[0].pings, 1.0);
  EXPECT_THROW(pipe.Observe(Snapshot(kT0 - 600.0, 0, 0), {}, kT0 + 120.0, &a), InputError);
  EXPECT_EQ(pipe.state().zone_sums[0], s.zone_sums[0]);
  // Update 3, after a gap longer than max_snapshot_age_s: the sums start again.
  pipe.Observe(Snapshot(kT0 + 500.0, 0, 0), {ping(kT0 + 490.0, 8800.0, 0.02)}, kT0 + 500.0, &a);
  EXPECT_THAT(a.zone_note, HasSubstr("starts again"));
  EXPECT_EQ(pipe.state().zone_sums[0].pings, 1.0);  // the new ping only
  EXPECT_EQ(a.lanes[0].zone_severity, 1.0);         // below onset: nothing learnt
}

TEST(ZoneInputs, ConfigKeysAndTheirErrors) {
  const std::string base =
      "[planner]\nstart_m = 0.0\nend_m = 10000.0\nlanes = 1\nzone_inputs = true\n";
  const std::string zone =
      "[zone_inputs]\nstart_m = 8600.0\nend_m = 9200.0\nspeed_limit_mps = 30.0\ndynamic = true\n"
      "onset_density_veh_per_m = 0.03\nfull_density_veh_per_m = 0.16\n"
      "congested_speed_limit_mps = 18.0\n";
  io::Config c = io::Config::FromString(base + zone, "p.toml");
  const ControlOptions on = ParseControlOptions(c);
  c.CheckAllKeysUsed();
  EXPECT_TRUE(on.zone_inputs.enabled);
  EXPECT_EQ(on.zone_inputs.zone.end_m, 9200.0);
  EXPECT_EQ(on.zone_inputs.zone.law.congested_speed_limit_mps, 18.0);
  EXPECT_THAT(ControlConfigError(base), HasSubstr("missing required table [zone_inputs]"));
  EXPECT_THAT(ControlConfigError("[planner]\nstart_m = 0.0\nend_m = 10000.0\nlanes = 1\n" + zone),
              HasSubstr("only read with planner.zone_inputs = true"));
  EXPECT_THAT(ControlConfigError(base + "[zone_inputs]\nstart_m = 8600.0\nend_m = 9200.0\n"
                                        "speed_limit_mps = 30.0\ndynamic = true\n"
                                        "onset_density_veh_per_m = 0.03\n"
                                        "full_density_veh_per_m = 0.16\n"
                                        "congested_speed_limit_mps = 31.0\n"),
              HasSubstr("p.toml:13: key 'zone_inputs.congested_speed_limit_mps'"));
  EXPECT_THAT(ControlConfigError("[planner]\nstart_m = 0.0\nend_m = 10000.0\nlanes = 1\n"
                                 "zone_inputs = 2\n"),
              HasSubstr("p.toml:5: key 'planner.zone_inputs'"));
}

}  // namespace
}  // namespace vsl::control
