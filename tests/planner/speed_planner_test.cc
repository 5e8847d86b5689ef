#include "src/planner/speed_planner.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "src/design/kernel_smoothing.h"
#include "src/model/input_error.h"

namespace vsl::planner {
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

PlannerOptions Corridor() {
  PlannerOptions o;
  o.start_m = 0.0;
  o.end_m = 15000.0;
  o.grid_step_m = 100.0;
  o.lane_nums = {1, 2, 3};
  o.design.queue_density_veh_per_m = 0.16;
  o.max_snapshot_age_s = 300.0;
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
  const PlannerOptions o = Corridor();
  // rho_b below the density at the frontier (0.173 veh/m: the speed there is the mean of
  // 6 and 28 m/s), so the design builds a buffer (buffer_design.h step 2).
  auto policy = std::make_shared<FakePolicy>(0.12);
  SpeedPlanner sp(o, policy);
  // Queue segments 8250 and 8750 (6 m/s), free from 9250: frontier at 9000 in every update.
  sp.AddHistory(Snapshot(kT0, 8000, 9000));
  sp.AddHistory(Snapshot(kT0 + 60, 8000, 9000));
  EXPECT_EQ(policy->calls, 0);
  const Plan plan = sp.Update(Snapshot(kT0 + 120, 8000, 9000), {}, kT0 + 150);
  EXPECT_EQ(policy->calls, 1);       // one batched forward call ...
  EXPECT_EQ(policy->rows, 3u);       // ... with one row per lane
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
    design::SpeedProfile raw(Snapshot(0, 8000, 9000).position_m,
                             Snapshot(0, 8000, 9000).speed_mps);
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
      const int want = x[i] >= L.design.buffer_start_m && x[i] <= x_bn           ? 2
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
  SpeedPlanner sp(Corridor(), policy);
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
  SpeedPlanner sp(Corridor(), policy);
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
  SpeedPlanner sp(Corridor(), policy);
  const Plan plan = sp.Update(Snapshot(kT0, 8000, 9000), {}, kT0);
  EXPECT_EQ(policy->calls, 0);
  EXPECT_EQ(plan.lanes[0].bottleneck.frontiers.at(0).type, design::FrontierType::kTransient);
}

TEST(SpeedPlannerTest, FailedUpdateLeavesHistoryUntouched) {
  auto policy = std::make_shared<FakePolicy>(0.2);
  SpeedPlanner sp(Corridor(), policy);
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
  SpeedPlanner sp(Corridor(), policy);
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
  PlannerOptions o = Corridor();
  o.end_m = 5000.0;
  auto far = std::make_shared<FakePolicy>(0.2, std::vector<double>{-6000.0, 0.0});
  try {
    SpeedPlanner sp(o, far);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("obs_positions_m[0] = -6000"));
  }
  auto unsorted = std::make_shared<FakePolicy>(0.2, std::vector<double>{0.0, -500.0});
  EXPECT_THROW(SpeedPlanner(o, unsorted), InputError);
}

TEST(SpeedPlannerTest, ObservationPointsOutsideTheCorridorAreClampedAndCounted) {
  PlannerOptions o = Corridor();
  auto policy = std::make_shared<FakePolicy>(0.2, std::vector<double>{-9500.0, 0.0, 6500.0});
  SpeedPlanner sp(o, policy);
  for (int k = 0; k < 2; ++k) sp.AddHistory(Snapshot(kT0 + 60 * k, 8000, 9000));
  const Plan plan = sp.Update(Snapshot(kT0 + 120, 8000, 9000), {}, kT0 + 120);
  ASSERT_TRUE(plan.lanes[0].policy_queried);
  EXPECT_EQ(plan.lanes[0].obs_outside_corridor, 2u);
}

}  // namespace
}  // namespace vsl::planner
