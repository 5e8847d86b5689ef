#include "src/control/mpc_planner.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "src/control/control_options.h"
#include "src/io/config.h"
#include "src/util/input_error.h"
#include "tests/control/test_planner.h"

namespace vsl::control {
namespace {

using ::testing::HasSubstr;

constexpr double kT0 = 1700000000.0;

std::vector<double> Grid(double length_m, double step_m) {
  std::vector<double> x;
  for (double s = 0.0; s <= length_m + 1e-9; s += step_m) x.push_back(s);
  return x;
}

// A slow-down and recovery: free flow, a linear drop into a queue at `queue` m/s on
// [7000, 8500], a linear recovery, free flow again (grid speeds, linear in between).
std::vector<double> Congested(const std::vector<double>& x, double free = 28.0,
                              double queue = 6.0) {
  std::vector<double> v(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double s = x[i];
    if (s < 6000.0 || s > 9500.0) {
      v[i] = free;
    } else if (s < 7000.0) {
      v[i] = free + (queue - free) * (s - 6000.0) / 1000.0;
    } else if (s <= 8500.0) {
      v[i] = queue;
    } else {
      v[i] = queue + (free - queue) * (s - 8500.0) / 1000.0;
    }
  }
  return v;
}

// s_hat(t): the linear interpolation of the ETA grid (header, step 1).
double EtaPosition(const MpcPlanner& p, double t) {
  const auto& ts = p.eta_t_s();
  const auto& ss = p.eta_s_m();
  if (t <= ts.front()) return ss.front();
  if (t >= ts.back()) return ss.back();
  const std::size_t k =
      static_cast<std::size_t>(std::upper_bound(ts.begin(), ts.end(), t) - ts.begin()) - 1;
  return ss[k] + (ss[k + 1] - ss[k]) * (t - ts[k]) / (ts[k + 1] - ts[k]);
}

TEST(MpcEtaTest, PiecewiseConstantSpeedMatchesTheClosedForm) {
  // v = 30 on [0, 400), 10 on [400, 1300), 20 on [1300, 2000], on a non-equidistant grid
  // whose intervals each lie inside one piece.
  const std::vector<double> s = {0.0, 150.0, 400.0, 1000.0, 1300.0, 2000.0};
  const std::vector<double> u = {30.0, 30.0, 10.0, 10.0, 20.0};
  auto closed = [](double x) {  // t(x) - t0 = int_0^x ds / v(s)
    if (x <= 400.0) return x / 30.0;
    if (x <= 1300.0) return 400.0 / 30.0 + (x - 400.0) / 10.0;
    return 400.0 / 30.0 + 90.0 + (x - 1300.0) / 20.0;
  };
  std::vector<double> t(s.size());
  EstimateArrivalTimes(s.data(), u.data(), s.size(), 5.0, t.data());
  for (std::size_t i = 0; i < s.size(); ++i)
    EXPECT_NEAR(t[i], 5.0 + closed(s[i]), 1e-12) << "s = " << s[i];
  // The paper's printed integrand (v instead of 1/v) would give 5 + 30 * 150 at s_1.
  EXPECT_NEAR(t[1], 10.0, 1e-12);
  const std::vector<double> bad = {30.0, 0.0, 10.0, 10.0, 20.0};
  EXPECT_THROW(EstimateArrivalTimes(s.data(), bad.data(), s.size(), 0.0, t.data()), InputError);
}

TEST(MpcEtaTest, LinearSpeedIsIntegratedExactly) {
  // v(s) = v0 + g s: int_0^s ds / v = ln(v(s) / v0) / g.
  const double v0 = 8.0, g = 0.01;
  std::vector<double> s, v;
  for (double x = 0.0; x <= 2000.0; x += 250.0) {
    s.push_back(x);
    v.push_back(v0 + g * x);
  }
  const std::vector<double> t = EstimateArrivalTimesLinear(s.data(), v.data(), s.size(), 0.0, 1.0);
  for (std::size_t i = 0; i < s.size(); ++i)
    EXPECT_NEAR(t[i], std::log((v0 + g * s[i]) / v0) / g, 1e-9) << "s = " << s[i];
  // A standstill is floored: 100 m at the floor 2 m/s takes 50 s.
  const std::vector<double> s2 = {0.0, 100.0}, v2 = {0.0, 0.0};
  EXPECT_NEAR(EstimateArrivalTimesLinear(s2.data(), v2.data(), 2, 0.0, 2.0)[1], 50.0, 1e-12);
  EXPECT_DOUBLE_EQ(LogMeanSpeed(7.0, 7.0), 7.0);
  EXPECT_NEAR(LogMeanSpeed(1.0, std::exp(1.0)), std::exp(1.0) - 1.0, 1e-12);
  EXPECT_NEAR(LogMeanSpeed(10.0, 10.0 + 1e-9), 10.0 + 0.5e-9, 1e-12);  // no 0/0
}

TEST(MpcPlannerTest, ConstantSpeedEtaGivesZeroAcceleration) {
  const std::vector<double> x = Grid(15000.0, 100.0);
  const std::vector<double> v(x.size(), 25.0);
  MpcPlanner p(MpcOptions{});
  std::vector<double> target(x.size());
  const MpcReport r = p.Plan(x.data(), v.data(), x.size(), target.data());
  ASSERT_EQ(r.status, MpcStatus::kSolved) << r.message;
  EXPECT_TRUE(r.used());
  EXPECT_TRUE(r.solver_called);
  EXPECT_EQ(r.ipopt_status, "Solve_Succeeded");
  EXPECT_GT(r.iterations, 0);
  EXPECT_NEAR(r.horizon_s, 600.0, 1e-9);
  const MpcTrajectory& tr = p.trajectory();
  ASSERT_EQ(tr.s_m.size(), r.steps + 1);
  // The optimum is a = 0 on the ETA itself (s^p = s_hat); the interior-point method stops
  // within its tolerance of the bound d = 0: a fraction of a metre on 15 km.
  for (double a : tr.a_mps2) EXPECT_LT(std::fabs(a), 1e-4);
  for (std::size_t k = 0; k < tr.s_m.size(); ++k) {
    EXPECT_NEAR(tr.s_m[k], tr.s_hat_m[k], 1.0) << "t = " << tr.t_s[k];
    EXPECT_NEAR(tr.s_hat_m[k], 25.0 * tr.t_s[k], 1e-6);
  }
  EXPECT_LT(r.objective, 1e-6);
  for (double u : target) EXPECT_NEAR(u, 25.0, 1e-3);
}

TEST(MpcPlannerTest, CongestedProfileSatisfiesEveryConstraint) {
  const std::vector<double> x = Grid(15000.0, 100.0);
  const std::vector<double> v = Congested(x);
  MpcOptions o;
  o.d_max_m = 200.0;
  o.v_min_mps = 2.0;
  o.v_max_mps = 32.0;
  o.time_step_s = 4.0;
  MpcPlanner p(o);
  std::vector<double> target(x.size());
  const MpcReport r = p.Plan(x.data(), v.data(), x.size(), target.data());
  ASSERT_EQ(r.status, MpcStatus::kSolved) << r.message;
  const MpcTrajectory& tr = p.trajectory();
  const std::size_t m = r.steps;
  ASSERT_EQ(tr.t_s.size(), m + 1);
  ASSERT_EQ(tr.a_mps2.size(), m);
  // T^p refines T: every ETA time is a node, and no step exceeds time_step_s.
  for (double t : p.eta_t_s())
    EXPECT_TRUE(std::binary_search(tr.t_s.begin(), tr.t_s.end(), t)) << "t = " << t;
  for (std::size_t k = 0; k < m; ++k) EXPECT_LE(tr.t_s[k + 1] - tr.t_s[k], o.time_step_s + 1e-9);
  // Start on the ETA with the traffic's speed.
  EXPECT_DOUBLE_EQ(tr.s_m[0], 0.0);
  EXPECT_DOUBLE_EQ(tr.v_mps[0], 28.0);
  double max_delay = 0.0;
  for (std::size_t k = 0; k <= m; ++k) {
    EXPECT_NEAR(tr.s_hat_m[k], EtaPosition(p, tr.t_s[k]), 1e-6);
    const double d = tr.s_hat_m[k] - tr.s_m[k];
    max_delay = std::max(max_delay, d);
    EXPECT_GE(d, -1e-6) << "ahead of the ETA at t = " << tr.t_s[k];
    EXPECT_LE(d, o.d_max_m + 1e-6) << "too far behind at t = " << tr.t_s[k];
    EXPECT_GE(tr.v_mps[k], o.v_min_mps - 1e-9);
    EXPECT_LE(tr.v_mps[k], o.v_max_mps + 1e-9);
    if (k < m) {  // double integrator with a zero-order hold (eq. ss)
      const double h = tr.t_s[k + 1] - tr.t_s[k], a = tr.a_mps2[k];
      EXPECT_NEAR(tr.s_m[k + 1], tr.s_m[k] + h * tr.v_mps[k] + 0.5 * h * h * a, 1e-5);
      EXPECT_NEAR(tr.v_mps[k + 1], tr.v_mps[k] + h * a, 1e-9);
    }
  }
  EXPECT_NEAR(r.max_delay_m, max_delay, 1e-9);
  EXPECT_LE(r.max_violation, 1e-4);
  // The delay bound is what shapes this plan: it is active, and the plan slows down well
  // before the queue and more gently than the ETA.
  EXPECT_GT(max_delay, 0.9 * o.d_max_m);
  // Target at x = v^p when s^p reaches x: check the grid points against an independent
  // root of s_k + v_k tau + a_k tau^2 / 2 = x.
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i] >= tr.s_m[m]) {
      EXPECT_DOUBLE_EQ(target[i], tr.v_mps[m]);
      continue;
    }
    std::size_t k = 0;
    while (tr.s_m[k + 1] < x[i]) ++k;
    const double h = tr.t_s[k + 1] - tr.t_s[k], a = tr.a_mps2[k];
    double lo = 0.0, hi = h;
    for (int it = 0; it < 200; ++it) {
      const double mid = 0.5 * (lo + hi);
      (tr.s_m[k] + tr.v_mps[k] * mid + 0.5 * a * mid * mid < x[i] ? lo : hi) = mid;
    }
    EXPECT_NEAR(target[i], tr.v_mps[k] + a * lo, 1e-4) << "x = " << x[i];
    EXPECT_GE(target[i], o.v_min_mps - 1e-9);
    EXPECT_LE(target[i], o.v_max_mps + 1e-9);
  }
  // Upstream of the drop the plan already slows (it anticipates); it never brakes harder
  // than the ETA's own deceleration into the queue.
  const double eta_min = *std::min_element(v.begin(), v.end());
  EXPECT_LT(target[60], 27.0);  // x = 6000: the ETA is still at 28 m/s there
  double max_decel = 0.0;
  for (double a : tr.a_mps2) max_decel = std::max(max_decel, -a);
  EXPECT_LT(max_decel, 0.5);
  EXPECT_GE(*std::min_element(target.begin(), target.end()), eta_min - 3.0);
}

TEST(MpcPlannerTest, HorizonEndsInsideTheGridAndTheSmoothedProfileTakesOver) {
  const std::vector<double> x = Grid(15000.0, 100.0);
  const std::vector<double> v = Congested(x);
  MpcOptions o;
  o.horizon_m = 5050.0;  // inside the interval [5000, 5100]
  MpcPlanner p(o);
  std::vector<double> target(x.size());
  const MpcReport r = p.Plan(x.data(), v.data(), x.size(), target.data());
  ASSERT_TRUE(r.used()) << r.message;
  EXPECT_DOUBLE_EQ(r.horizon_end_m, 5050.0);
  EXPECT_DOUBLE_EQ(p.eta_s_m().back(), 5050.0);
  EXPECT_EQ(p.eta_s_m().size(), 52u);  // 0, 100, ..., 5000, 5050
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i] > 5050.0) {
      EXPECT_EQ(target[i], v[i]) << "x = " << x[i];
    }
  }
}

TEST(MpcPlannerTest, VmaxBelowTheEtaIsInfeasibleAndFallsBack) {
  const std::vector<double> x = Grid(15000.0, 100.0);
  const std::vector<double> v(x.size(), 30.0);
  MpcOptions o;
  o.v_max_mps = 20.0;  // 10 m/s slower than the ETA: 100 m behind after about 10 s
  o.d_max_m = 100.0;
  MpcPlanner p(o);
  std::vector<double> target(x.size(), -1.0);
  const MpcReport r = p.Plan(x.data(), v.data(), x.size(), target.data());
  EXPECT_EQ(r.status, MpcStatus::kInfeasible);
  EXPECT_STREQ(MpcStatusName(r.status), "infeasible");
  EXPECT_FALSE(r.used());
  EXPECT_FALSE(r.solver_called);  // the pre-check proves it
  EXPECT_THAT(r.message, HasSubstr("fallback to the smoothed profile: infeasible"));
  EXPECT_THAT(r.message, HasSubstr("mpc.v_max_mps = 20"));
  EXPECT_THAT(r.message, HasSubstr("mpc.d_max_m = 100"));
  EXPECT_EQ(target, v);
}

TEST(MpcPlannerTest, JointInfeasibilityIsReportedByIpoptAndFallsBack) {
  // 30 m/s up to 3000 m, then a standstill (floored at 1 m/s) for 200 m; v_min = 5 m/s.
  // Each bound alone can be met (the pre-check passes), but keeping within 100 m of the
  // ETA until it reaches 3000 m and then never overtaking it at >= 5 m/s cannot.
  std::vector<double> x, v;
  for (double s = 0.0; s <= 3200.0 + 1e-9; s += 100.0) {
    x.push_back(s);
    v.push_back(s <= 3000.0 ? 30.0 : 0.0);
  }
  MpcOptions o;
  o.v_min_mps = 5.0;
  o.d_max_m = 100.0;
  MpcPlanner p(o);
  std::vector<double> target(x.size(), -1.0);
  const MpcReport r = p.Plan(x.data(), v.data(), x.size(), target.data());
  EXPECT_TRUE(r.solver_called);
  EXPECT_EQ(r.status, MpcStatus::kInfeasible) << r.message;
  EXPECT_EQ(r.ipopt_status, "Infeasible_Problem_Detected");
  EXPECT_THAT(r.message, HasSubstr("fallback to the smoothed profile: infeasible: ipopt "
                                   "Infeasible_Problem_Detected"));
  EXPECT_THAT(r.message, HasSubstr("(after Mehrotra: Maximum_Iterations_Exceeded in 50)"));
  EXPECT_EQ(target, v);
}

TEST(MpcPlannerTest, IterationLimitFallsBack) {
  const std::vector<double> x = Grid(15000.0, 100.0);
  const std::vector<double> v = Congested(x);
  MpcOptions o;
  o.max_iterations = 2;
  MpcPlanner p(o);
  std::vector<double> target(x.size());
  const MpcReport r = p.Plan(x.data(), v.data(), x.size(), target.data());
  EXPECT_EQ(r.status, MpcStatus::kMaxIterations);
  EXPECT_EQ(r.iterations, 4);  // 2 with Mehrotra, 2 with the filter line search
  EXPECT_THAT(r.message, HasSubstr("(after Mehrotra: Maximum_Iterations_Exceeded in 2)"));
  EXPECT_THAT(r.message, HasSubstr("mpc.max_iterations = 2"));
  EXPECT_EQ(target, v);
  // The same planner recovers on the next call with a feasible, easy problem.
  const std::vector<double> c(x.size(), 20.0);
  MpcOptions o2;
  MpcPlanner p2(o2);
  EXPECT_TRUE(p2.Plan(x.data(), c.data(), x.size(), target.data()).used());
}

TEST(MpcPlannerTest, BadInputThrows) {
  MpcPlanner p(MpcOptions{});
  std::vector<double> x = {0.0, 100.0, 100.0}, v = {10.0, 10.0, 10.0}, t(3);
  EXPECT_THROW(p.Plan(x.data(), v.data(), 3, t.data()), InputError);
  x = {0.0, 100.0, 200.0};
  v = {10.0, -1.0, 10.0};
  EXPECT_THROW(p.Plan(x.data(), v.data(), 3, t.data()), InputError);
  EXPECT_THROW(p.Plan(x.data(), v.data(), 1, t.data()), InputError);
}

TEST(MpcOptionsTest, ValidateNamesTheKeyAndValue) {
  struct Case {
    void (*set)(MpcOptions*);
    const char* want;
  } cases[] = {
      {[](MpcOptions* o) { o->d_max_m = -1.0; }, "mpc.d_max_m must be finite and > 0, got -1"},
      {[](MpcOptions* o) { o->v_min_mps = -0.5; },
       "mpc.v_min_mps must be finite and >= 0, got -0.5"},
      {[](MpcOptions* o) { o->v_max_mps = 1.0; },
       "mpc.v_max_mps must be finite and > v_min_mps = 1, got 1"},
      {[](MpcOptions* o) { o->horizon_m = 0.0; }, "mpc.horizon_m must be finite and > 0, got 0"},
      {[](MpcOptions* o) { o->time_step_s = NAN; },
       "mpc.time_step_s must be finite and > 0, got nan"},
      {[](MpcOptions* o) { o->eta_min_speed_mps = 0.0; }, "mpc.eta_min_speed_mps must be"},
      {[](MpcOptions* o) { o->max_iterations = 0; },
       "mpc.max_iterations must be an integer in [1, 100000], got 0"},
      {[](MpcOptions* o) { o->tolerance = 1.0; },
       "mpc.tolerance must be finite and in (0, 1), got 1"},
  };
  EXPECT_NO_THROW(MpcOptions{}.Validate());
  for (const Case& c : cases) {
    MpcOptions o;
    c.set(&o);
    try {
      o.Validate();
      ADD_FAILURE() << "no error for " << c.want;
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr(c.want));
    }
    EXPECT_THROW(MpcPlanner{o}, InputError);
  }
}

TEST(MpcOptionsTest, ConfigTableIsStrictAndNamesFileLineAndKey) {
  EXPECT_THAT(ControlConfigError("[planner]\n[mpc]\nd_max_m = -5.0\n"),
              HasSubstr("p.toml:3: key 'mpc.d_max_m': must be finite and > 0, got -5"));
  EXPECT_THAT(ControlConfigError("[planner]\n[mpc]\nv_min_mps = 3.0\nv_max_mps = 2.0\n"),
              HasSubstr("p.toml:4: key 'mpc.v_max_mps': must be finite and > v_min_mps = 3"));
  EXPECT_THAT(ControlConfigError("[planner]\n[mpc]\nmax_iterations = 2.5\n"),
              HasSubstr("p.toml:3: key 'mpc.max_iterations': expected an integer"));
  EXPECT_THAT(ControlConfigError("[planner]\n[mpc]\nmax_iterations = 0\n"),
              HasSubstr("key 'mpc.max_iterations': must be an integer in [1, 100000], got 0"));
  EXPECT_THAT(ControlConfigError("[planner]\n[mpc]\ndmax_m = 5.0\n"),
              HasSubstr("p.toml:3: key 'mpc.dmax_m': unknown key"));
  EXPECT_EQ(ControlConfigError("[planner]\n[mpc]\nd_max_m = 150.0\ntime_step_s = 3\n"), "no error");
  // The shipped config documents the defaults.
  io::Config c = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/planner.toml");
  const MpcOptions m = ParseControlOptions(c).mpc, d;
  EXPECT_EQ(m.d_max_m, d.d_max_m);
  EXPECT_EQ(m.v_min_mps, d.v_min_mps);
  EXPECT_EQ(m.v_max_mps, d.v_max_mps);
  EXPECT_EQ(m.horizon_m, d.horizon_m);
  EXPECT_EQ(m.time_step_s, d.time_step_s);
  EXPECT_EQ(m.eta_min_speed_mps, d.eta_min_speed_mps);
  EXPECT_EQ(m.max_iterations, d.max_iterations);
  EXPECT_EQ(m.tolerance, d.tolerance);
}

// Segments every 500 m: `queue` m/s on [q0, q1], 28 m/s elsewhere.
TseSnapshot Snapshot(double t, double q0, double q1, double queue = 6.0) {
  TseSnapshot s;
  s.time_s = t;
  s.source = "test";
  for (double x = 250.0; x < 15000.0; x += 500.0) {
    s.position_m.push_back(x);
    s.speed_mps.push_back(x >= q0 && x <= q1 ? queue : 28.0);
  }
  return s;
}

TEST(MpcSpeedPlannerTest, PlansEveryLaneWithoutAPolicyAndSharesIdenticalLanes) {
  ControlOptions o;
  o.design.queue_density_veh_per_m = 0.16;
  TestPlanner sp(o, nullptr, TargetMode::kMpc);
  EXPECT_EQ(sp.pipeline().mode(), TargetMode::kMpc);
  sp.AddHistory(Snapshot(kT0, 8000, 9000));
  sp.AddHistory(Snapshot(kT0 + 60, 8000, 9000));
  // Pings slow lane 3 down near 3000 m: its profile differs, lanes 1 and 2 share a plan.
  std::vector<Ping> pings;
  for (int k = 0; k < 30; ++k)
    pings.push_back({"av", kT0 + 150 - 2.0 * (29 - k), 3000.0 + 10.0 * k, 3, 12.0});
  const Plan plan = sp.Update(Snapshot(kT0 + 120, 8000, 9000), pings, kT0 + 150);
  EXPECT_EQ(plan.mode, TargetMode::kMpc);
  EXPECT_EQ(plan.policy_queries, 0u);
  EXPECT_EQ(plan.mpc_solves, 2u);
  ASSERT_EQ(plan.lanes.size(), 3u);
  EXPECT_EQ(plan.lanes[0].mpc_reused_from_lane, -1);
  EXPECT_EQ(plan.lanes[1].mpc_reused_from_lane, 1);
  EXPECT_EQ(plan.lanes[2].mpc_reused_from_lane, -1);
  EXPECT_EQ(plan.lanes[1].target_mps, plan.lanes[0].target_mps);
  EXPECT_NE(plan.lanes[2].target_mps, plan.lanes[0].target_mps);
  MpcPlanner direct(o.mpc);
  for (const LanePlan& L : plan.lanes) {
    ASSERT_TRUE(L.mpc.has_value());
    EXPECT_EQ(L.mpc->status, MpcStatus::kSolved) << L.mpc->message;
    EXPECT_FALSE(L.policy_queried);
    ASSERT_TRUE(L.bottleneck.standing_bottleneck_m.has_value());  // still identified
    for (int g : L.max_headway) EXPECT_EQ(g, o.design.gap_elsewhere);
    // The target is the MPC's on the lane's smoothed profile.
    std::vector<double> want(plan.grid_x.size());
    direct.Plan(plan.grid_x.data(), L.smoothed_mps.data(), want.size(), want.data());
    EXPECT_EQ(L.target_mps, want);
    EXPECT_NE(L.target_mps, L.smoothed_mps);
  }
}

TEST(MpcSpeedPlannerTest, SolverFallbackKeepsThePlanValid) {
  ControlOptions o;
  o.mpc.v_max_mps = 20.0;  // free flow at 28 m/s cannot be followed within d_max
  TestPlanner sp(o, nullptr, TargetMode::kMpc);
  const Plan plan = sp.Update(Snapshot(kT0, 0, 0), {}, kT0 + 10);
  for (const LanePlan& L : plan.lanes) {
    ASSERT_TRUE(L.mpc.has_value());
    EXPECT_EQ(L.mpc->status, MpcStatus::kInfeasible);
    EXPECT_EQ(L.target_mps, L.smoothed_mps);
  }
  EXPECT_EQ(sp.updates(), 1u);
}

}  // namespace
}  // namespace vsl::control
