// The AV vehicle controller (src/microsim/vehicle_controller.h) on synthetic leader
// profiles, without SUMO: one follower behind a scripted leader, integrated with the
// ballistic update SUMO uses (x += (v + v_next) / 2 dt), a = 1, b = 1.5 m/s^2, dt = 0.5 s.
#include "src/microsim/vehicle_controller.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <vector>

#include "src/util/input_error.h"

namespace vsl::microsim {
namespace {

using ::testing::HasSubstr;

constexpr double kDt = 0.5, kA = 1.0, kB = 1.5, kLength = 5.0;

VehicleControllerOptions Fs(double catch_up = 1.0) {
  VehicleControllerOptions o;
  o.mode = AvControlMode::kFollowerStopper;
  o.catch_up_speed_mps = catch_up;
  return o;
}

struct Trace {
  double min_gap = std::numeric_limits<double>::infinity();
  double max_speed = 0.0;
  double final_gap = 0.0, final_speed = 0.0, final_leader_speed = 0.0;
  double max_decel = 0.0, max_accel = 0.0;
};

// leader(t) -> leader speed (m/s); the leader's front starts gap0 + length ahead.
Trace Follow(const VehicleControllerOptions& o, double v0, double gap0, double target,
             double time_gap, double seconds, const std::function<double(double)>& leader) {
  double x = 0.0, v = v0, xl = gap0 + kLength, vl = leader(0.0);
  Trace tr;
  for (double t = 0.0; t < seconds; t += kDt) {
    ControllerInput in;
    in.speed_mps = v;
    in.leader_speed_mps = vl;
    in.gap_m = xl - kLength - x;
    in.target_mps = target;
    in.time_gap_s = time_gap;
    in.speed_limit_mps = 30.0;
    const double vn = NextSpeed(o, in, kA, kB, kDt);
    const double vln = leader(t + kDt);
    x += 0.5 * (v + vn) * kDt;
    xl += 0.5 * (vl + vln) * kDt;
    tr.max_decel = std::max(tr.max_decel, (v - vn) / kDt);
    tr.max_accel = std::max(tr.max_accel, (vn - v) / kDt);
    v = vn;
    vl = vln;
    tr.min_gap = std::min(tr.min_gap, xl - kLength - x);
    tr.max_speed = std::max(tr.max_speed, v);
  }
  tr.final_gap = xl - kLength - x;
  tr.final_speed = v;
  tr.final_leader_speed = vl;
  return tr;
}

TEST(VehicleControllerTest, ReachesTheTargetOnAFreeRoad) {
  const VehicleControllerOptions o = Fs();
  double v = 0.0;
  for (int k = 0; k < 120; ++k) {  // 60 s
    ControllerInput in;
    in.speed_mps = v;
    in.target_mps = 22.0;
    in.speed_limit_mps = 30.0;
    const double vn = NextSpeed(o, in, kA, kB, kDt);
    EXPECT_LE(vn - v, kA * kDt + 1e-12);  // never faster than the vType's acceleration
    EXPECT_LE(vn, 22.0 + 1e-12);          // no leader: no catch-up, the target is the speed
    v = vn;
  }
  EXPECT_DOUBLE_EQ(v, 22.0);
  // A target above the lane's limit is capped there.
  ControllerInput in;
  in.speed_mps = 30.0;
  in.target_mps = 40.0;
  in.speed_limit_mps = 30.0;
  EXPECT_DOUBLE_EQ(FollowerStopperCommand(o, in), 30.0);
  // And slowing down to a lower target happens at b.
  const Trace tr = Follow(o, 30.0, std::numeric_limits<double>::infinity(), 10.0, 1.2, 60.0,
                          [](double) { return 30.0; });
  EXPECT_NEAR(tr.final_speed, 10.0, 1e-9);
  EXPECT_NEAR(tr.max_decel, kB, 1e-9);
}

TEST(VehicleControllerTest, NeverClosesBelowTheMinimumGap) {
  const VehicleControllerOptions o = Fs();
  // Leader profiles, all within the follower's deceleration b: a stop from 25 m/s at b, a
  // stop-and-go wave 5 <-> 20 m/s, a slow leader appearing 80 m ahead of a fast AV.
  const std::function<double(double)> leaders[] = {
      [](double t) { return std::max(0.0, 25.0 - kB * std::max(0.0, t - 20.0)); },
      [](double t) { return 12.5 + 7.5 * std::sin(2.0 * M_PI * t / 60.0); },
      [](double) { return 8.0; },
  };
  const double starts[][2] = {{25.0, 40.0}, {12.5, 30.0}, {30.0, 250.0}};
  for (int k = 0; k < 3; ++k)
    for (double tg : {1.2, 1.6, 2.0}) {
      const Trace tr = Follow(o, starts[k][0], starts[k][1], 30.0, tg, 300.0, leaders[k]);
      SCOPED_TRACE("profile " + std::to_string(k) + ", time gap " + std::to_string(tg));
      // The stop band's standstill gap dx0_1 is the floor, less what one step of reaction at
      // the deceleration bound can lose (b dt^2): the AV never gets closer.
      EXPECT_GE(tr.min_gap, o.standstill_gaps_m[0] - kB * kDt * kDt);
      EXPECT_LE(tr.max_decel, kB + 1e-9);
    }
  // At a constant leader speed the AV settles at band 2, the time headway of its gap
  // setting: dx_2 = dx0_2 + T v_l (closing from above, never below it).
  for (double tg : {1.2, 1.6, 2.0}) {
    const Trace tr = Follow(o, 30.0, 300.0, 30.0, tg, 600.0, [](double) { return 15.0; });
    EXPECT_NEAR(tr.final_speed, 15.0, 1e-6);
    EXPECT_NEAR(tr.final_gap, o.standstill_gaps_m[1] + tg * 15.0, 1e-3);
    EXPECT_GE(tr.min_gap, o.standstill_gaps_m[1] + tg * 15.0 - 0.05);
  }
}

TEST(VehicleControllerTest, ClosesAnOpenGapBehindAFasterLeader) {
  const VehicleControllerOptions o = Fs();
  // AV at 10 m/s, 200 m behind a leader at 20 m/s, target 25: it speeds up and closes to the
  // equilibrium gap of band 2 at the leader's speed.
  const Trace tr = Follow(o, 10.0, 200.0, 25.0, 1.2, 300.0, [](double) { return 20.0; });
  EXPECT_NEAR(tr.final_speed, 20.0, 1e-6);
  EXPECT_NEAR(tr.final_gap, o.standstill_gaps_m[1] + 1.2 * 20.0, 1e-3);
  EXPECT_GT(tr.max_speed, 20.0);  // it had to drive faster than the leader to close in
  // A leader faster than the target: the gap-closing term lets the AV exceed the target by up
  // to v_catch while the gap is open (Stern et al.'s PI with saturation), and no more.
  const Trace a = Follow(o, 20.0, 100.0, 20.0, 1.2, 200.0, [](double) { return 28.0; });
  EXPECT_NEAR(a.final_speed, 20.0 + o.catch_up_speed_mps, 1e-9);
  EXPECT_LE(a.max_speed, 20.0 + o.catch_up_speed_mps + 1e-9);
  const Trace b = Follow(Fs(0.0), 20.0, 100.0, 20.0, 1.2, 200.0, [](double) { return 28.0; });
  EXPECT_NEAR(b.final_speed, 20.0, 1e-9);  // without it, the target is a cap
}

TEST(VehicleControllerTest, BandsFollowEquationTwo) {
  const VehicleControllerOptions o = Fs();
  ControllerInput in;
  in.speed_mps = 20.0;
  in.leader_speed_mps = 14.0;  // dv_- = -6
  in.time_gap_s = 1.6;
  const auto dx = FollowerStopperBands(o, in);
  EXPECT_DOUBLE_EQ(dx[0], 4.5 + 0.5 * 1.6 * 14.0 + 36.0 / 3.0);
  EXPECT_DOUBLE_EQ(dx[1], 5.25 + 1.0 * 1.6 * 14.0 + 36.0 / 2.0);
  EXPECT_DOUBLE_EQ(dx[2], 6.0 + 1.5 * 1.6 * 14.0 + 36.0 / 1.0);
  // Eq. (4) inside the bands: v' = min(v_l, U) = 14.
  in.target_mps = 25.0;
  in.speed_limit_mps = 30.0;
  in.gap_m = 0.5 * (dx[0] + dx[1]);
  EXPECT_NEAR(FollowerStopperCommand(o, in), 7.0, 1e-12);
  in.gap_m = 0.5 * (dx[1] + dx[2]);
  EXPECT_NEAR(FollowerStopperCommand(o, in), 14.0 + 0.5 * (25.0 - 14.0), 1e-12);
  in.gap_m = dx[0] - 0.1;
  EXPECT_DOUBLE_EQ(FollowerStopperCommand(o, in), 0.0);
  // A leader faster than the AV: no kinematic term.
  in.leader_speed_mps = 25.0;
  const auto dy = FollowerStopperBands(o, in);
  EXPECT_DOUBLE_EQ(dy[1], 5.25 + 1.6 * 25.0);
  // Lookahead: dx_3 behind a stopped leader at the limit (6 + 30^2 / (2 x 0.5)) + the band.
  EXPECT_DOUBLE_EQ(LeaderLookahead(o, 30.0, 2.0), 6.0 + 900.0 + 23.0);
}

TEST(VehicleControllerTest, ValidateNamesTheKey) {
  VehicleControllerOptions o = Fs();
  EXPECT_NO_THROW(o.Validate());
  o.standstill_gaps_m = {4.5, 4.0, 6.0};
  try {
    o.Validate();
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("av_controller.standstill_gaps_m = 4"));
  }
  o = Fs();
  o.band_decels_mps2 = {0.5, 1.0, 1.5};
  EXPECT_THROW(o.Validate(), InputError);
  o = Fs();
  o.catch_up_speed_mps = -1.0;
  EXPECT_THROW(o.Validate(), InputError);
  AvControlMode m;
  EXPECT_TRUE(ParseAvControlMode("follower_stopper", &m));
  EXPECT_EQ(m, AvControlMode::kFollowerStopper);
  EXPECT_FALSE(ParseAvControlMode("pid", &m));
}

// The gap opener over the FollowerStopper, integrated as Follow() does; returns the trace
// and, from t >= settle_s on, the follower's and the leader's speed ranges.
struct OpenerTrace {
  Trace tr;
  double v_min = 1e9, v_max = -1e9, vl_min = 1e9, vl_max = -1e9;
};

OpenerTrace FollowOpener(const VehicleControllerOptions& o, double v0, double gap0, double target,
                         double seconds, double settle_s,
                         const std::function<double(double)>& leader) {
  const VehicleControllerOptions fs = GapOpenerLowerLayer(o);
  GapOpenerState st;
  double x = 0.0, v = v0, xl = gap0 + kLength, vl = leader(0.0);
  OpenerTrace out;
  Trace& tr = out.tr;
  for (double t = 0.0; t < seconds; t += kDt) {
    ControllerInput in;
    in.speed_mps = v;
    in.leader_speed_mps = vl;
    in.gap_m = xl - kLength - x;
    in.target_mps = target;
    in.time_gap_s = 1.2;
    in.speed_limit_mps = 30.0;
    in.target_mps = GapOpenerDesiredSpeed(o.gap_opener, in, kDt, &st);
    const double vn = NextSpeed(fs, in, kA, kB, kDt);
    const double vln = leader(t + kDt);
    x += 0.5 * (v + vn) * kDt;
    xl += 0.5 * (vl + vln) * kDt;
    tr.max_decel = std::max(tr.max_decel, (v - vn) / kDt);
    v = vn;
    vl = vln;
    tr.min_gap = std::min(tr.min_gap, xl - kLength - x);
    if (t + kDt >= settle_s) {
      out.v_min = std::min(out.v_min, v);
      out.v_max = std::max(out.v_max, v);
      out.vl_min = std::min(out.vl_min, vl);
      out.vl_max = std::max(out.vl_max, vl);
    }
  }
  tr.final_gap = xl - kLength - x;
  tr.final_speed = v;
  tr.final_leader_speed = vl;
  return out;
}

VehicleControllerOptions Opener() {
  VehicleControllerOptions o;
  o.mode = AvControlMode::kGapOpener;
  return o;
}

TEST(GapOpenerTest, DampsTheWaveOfAnOscillatingLeader) {
  // A stop-and-go leader, 8 +- 6 m/s with a 60 s period; the reference is the mean speed
  // (what the smoothed TSE reports in such a queue). The FollowerStopper alone replays the
  // wave; the opener's speed swing is under half the leader's.
  const auto wave = [](double t) { return 8.0 + 6.0 * std::sin(2.0 * M_PI * t / 60.0); };
  const OpenerTrace g = FollowOpener(Opener(), 8.0, 30.0, 8.0, 1200.0, 600.0, wave);
  const double leader_swing = g.vl_max - g.vl_min, opener_swing = g.v_max - g.v_min;
  EXPECT_NEAR(leader_swing, 12.0, 0.1);
  EXPECT_LT(opener_swing, 0.5 * leader_swing);
  EXPECT_GT(g.tr.min_gap, 0.0);
  // The FollowerStopper on the same wave and target damps less (it caps the crests at the
  // target and replays the troughs).
  const VehicleControllerOptions fs = Fs();
  double v_min = 1e9, v_max = -1e9;
  double x = 0.0, v = 8.0, xl = 30.0 + kLength, vl = wave(0.0);
  for (double t = 0.0; t < 1200.0; t += kDt) {
    ControllerInput in;
    in.speed_mps = v;
    in.leader_speed_mps = vl;
    in.gap_m = xl - kLength - x;
    in.target_mps = 8.0;
    const double vn = NextSpeed(fs, in, kA, kB, kDt);
    x += 0.5 * (v + vn) * kDt;
    xl += 0.5 * (vl + wave(t + kDt)) * kDt;
    v = vn;
    vl = wave(t + kDt);
    if (t >= 600.0) v_min = std::min(v_min, v), v_max = std::max(v_max, v);
  }
  EXPECT_LT(opener_swing, 0.7 * (v_max - v_min));
}

TEST(GapOpenerTest, NeverClosesBelowTheFollowerStoppersMinimumGap) {
  // Hard stops of the leader at the vType's b from 25 m/s, a high target and a short start
  // gap: the FollowerStopper below keeps its guarantee (gap >= dx0_1 - b dt^2) whatever U is.
  const auto stops = [](double t) {
    const double p = std::fmod(t, 80.0);
    return p < 20.0 ? 25.0
                    : std::max(0.0, 25.0 - kB * (p - 20.0)) +
                          (p > 50.0 ? std::min(25.0, 1.0 * (p - 50.0)) : 0.0);
  };
  const OpenerTrace g = FollowOpener(Opener(), 25.0, 30.0, 30.0, 800.0, 0.0, stops);
  EXPECT_GE(g.tr.min_gap, 4.5 - kB * kDt * kDt - 1e-9);
  EXPECT_LE(g.tr.max_decel, kB + 1e-9);
}

TEST(GapOpenerTest, SettlesAtItsTimeHeadwayAndReachesTheReferenceOnAFreeRoad) {
  const VehicleControllerOptions o = Opener();
  const OpenerTrace g = FollowOpener(o, 10.0, 60.0, 10.0, 1200.0, 0.0, [](double) { return 10.0; });
  EXPECT_NEAR(g.tr.final_speed, 10.0, 1e-3);
  EXPECT_NEAR(g.tr.final_gap, o.gap_opener.time_headway_s * 10.0, 0.5);
  // No leader: U tends to the reference (filtered with tau_r) and never exceeds it.
  GapOpenerState st;
  ControllerInput in;
  in.speed_mps = 5.0;
  in.target_mps = 20.0;
  double u = 0.0;
  for (int k = 0; k < 2000; ++k) {
    u = GapOpenerDesiredSpeed(o.gap_opener, in, kDt, &st);
    EXPECT_LE(u, 20.0 + 1e-12);
    in.speed_mps = u;
  }
  EXPECT_NEAR(u, 20.0, 1e-6);
  // The lower layer is the FollowerStopper without its catch-up term.
  const VehicleControllerOptions fs = GapOpenerLowerLayer(o);
  EXPECT_EQ(fs.mode, AvControlMode::kFollowerStopper);
  EXPECT_EQ(fs.catch_up_speed_mps, 0.0);
}

TEST(GapOpenerTest, RateLimitAndSafeSpeedBoundTheDesiredSpeed) {
  const GapOpenerOptions o;
  GapOpenerState st;
  ControllerInput in;
  in.speed_mps = 10.0;
  in.target_mps = 30.0;
  in.speed_limit_mps = 30.0;
  // Free road, first step: U starts at v and rises by at most a_U dt.
  EXPECT_NEAR(GapOpenerDesiredSpeed(o, in, kDt, &st), 10.0 + o.accel_mps2 * kDt, 1e-12);
  // A stopped leader 6 m ahead: the safe speed max(0, 0 + (6 - 5 - 0.5 v) / 5) = 0 rules.
  in.gap_m = 6.0;
  in.leader_speed_mps = 0.0;
  EXPECT_EQ(GapOpenerDesiredSpeed(o, in, kDt, &st), 0.0);
}

TEST(GapOpenerTest, ReferenceIsTheMeanOrTheBrakingEnvelopeOfTheTargetsAhead) {
  GapOpenerOptions o;
  o.reference_lookahead_m = {0.0, 1000.0, 2000.0};
  const std::vector<double> ahead = {30.0, 20.0, 4.0};
  EXPECT_DOUBLE_EQ(GapOpenerReference(o, ahead), 18.0);
  o.reference = GapOpenerReferenceMode::kBraking;
  o.reference_decel_mps2 = 0.1;
  // min(30, sqrt(400 + 200), sqrt(16 + 400)) = sqrt(416).
  EXPECT_DOUBLE_EQ(GapOpenerReference(o, ahead), std::sqrt(416.0));
  // A slower target far ahead does not slow the AV before its ramp needs it.
  EXPECT_DOUBLE_EQ(GapOpenerReference(o, {20.0, 30.0, 30.0}), 20.0);
  EXPECT_THROW(GapOpenerReference(o, {1.0}), std::invalid_argument);
  GapOpenerReferenceMode m;
  EXPECT_TRUE(ParseGapOpenerReference("braking", &m));
  EXPECT_EQ(m, GapOpenerReferenceMode::kBraking);
  EXPECT_STREQ(GapOpenerReferenceName(m), "braking");
  EXPECT_FALSE(ParseGapOpenerReference("ahead", &m));
}

TEST(GapOpenerTest, ValidateNamesTheKey) {
  VehicleControllerOptions o = Opener();
  EXPECT_NO_THROW(o.Validate());
  AvControlMode m;
  EXPECT_TRUE(ParseAvControlMode("gap_opener", &m));
  EXPECT_EQ(m, AvControlMode::kGapOpener);
  EXPECT_STREQ(AvControlModeName(m), "gap_opener");
  const auto expect = [](VehicleControllerOptions bad, const std::string& what) {
    try {
      bad.Validate();
      FAIL() << "no error for " << what;
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr(what));
    }
  };
  VehicleControllerOptions b = Opener();
  b.gap_opener.reference_lookahead_m = {};
  expect(b, "av_controller.gap_opener.reference_lookahead_m");
  b = Opener();
  b.gap_opener.reference_lookahead_m = {0.0, -200.0};
  expect(b, "av_controller.gap_opener.reference_lookahead_m = -200");
  b = Opener();
  b.gap_opener.blend_high_headway_s = 0.5;
  expect(b, "av_controller.gap_opener.blend_high_headway_s = 0.5");
  b = Opener();
  b.gap_opener.max_headway_s = 1.0;
  expect(b, "av_controller.gap_opener.max_headway_s = 1");
  b = Opener();
  b.gap_opener.leader_gain = 2.0;
  expect(b, "av_controller.gap_opener.leader_gain = 2");
  b = Opener();
  b.gap_opener.decel_mps2 = 0.0;
  expect(b, "av_controller.gap_opener.decel_mps2 = 0");
  b = Opener();
  b.gap_opener.safe_time_constant_s = std::nan("");
  expect(b, "av_controller.gap_opener.safe_time_constant_s");
  b = Opener();
  b.gap_opener.reference = GapOpenerReferenceMode::kBraking;
  b.gap_opener.reference_decel_mps2 = 0.0;
  expect(b, "av_controller.gap_opener.reference_decel_mps2 = 0");
  // Other modes do not look at the opener's keys.
  b.mode = AvControlMode::kFollowerStopper;
  EXPECT_NO_THROW(b.Validate());
}

}  // namespace
}  // namespace vsl::microsim
