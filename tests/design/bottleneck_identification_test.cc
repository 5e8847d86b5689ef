#include "src/design/bottleneck_identification.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "src/util/input_error.h"

namespace vsl::design {
namespace {

constexpr double kFree = 28.0;
constexpr double kSlow = 7.0;

// INRIX-like segment centres every `dx` m on [0, 6000].
SpeedProfile Make(double dx, const std::function<double(double)>& v) {
  std::vector<double> x, s;
  for (double p = 0.0; p <= 6000.0 + 1e-9; p += dx) {
    x.push_back(p);
    s.push_back(v(p));
  }
  return SpeedProfile(x, s);
}

// Congested stretch [tail, head] (slow), free elsewhere.
SpeedProfile Queue(double tail, double head, double dx = 100.0) {
  return Make(dx, [=](double x) { return (x >= tail && x <= head) ? kSlow : kFree; });
}

TEST(FindFrontiers, FrontierIsTheDownstreamJumpFromCongestedToFree) {
  const FrontierOptions o;
  const auto f = FindFrontiers(o, Queue(2000.0, 4000.0));
  // The tail (free -> slow going downstream) is not a frontier; the head is, at the
  // boundary between the last slow knot (4000) and the first free knot (4100).
  ASSERT_EQ(f.size(), 1u);
  EXPECT_DOUBLE_EQ(f[0].position_m, 4050.0);
  EXPECT_DOUBLE_EQ(f[0].upstream_speed_mps, kSlow);
  EXPECT_DOUBLE_EQ(f[0].downstream_speed_mps, kFree);
  EXPECT_EQ(f[0].upstream_index, 40u);
}

TEST(FindFrontiers, NothingInFreeFlowUniformCongestionOrSmallDrops) {
  const FrontierOptions o;
  EXPECT_TRUE(FindFrontiers(o, Make(100.0, [](double) { return kFree; })).empty());
  EXPECT_TRUE(FindFrontiers(o, Make(100.0, [](double) { return kSlow; })).empty());
  // Jump of 5 m/s < min_speed_drop_mps.
  EXPECT_TRUE(
      FindFrontiers(o, Make(100.0, [](double x) { return x < 3000 ? 22.0 : 27.0; })).empty());
  // Large jump but the upstream side is not congested (20 > congested_speed_mps).
  FrontierOptions o2 = o;
  o2.min_speed_drop_mps = 5.0;
  EXPECT_TRUE(
      FindFrontiers(o2, Make(100.0, [](double x) { return x < 3000 ? 20.0 : 30.0; })).empty());
}

TEST(FindFrontiers, StaircaseRecoveryGivesOneFrontierAtTheHead) {
  const FrontierOptions o;
  const SpeedProfile p({0, 100, 200, 300, 400}, {5.0, 5.0, 15.0, 28.0, 28.0});
  const auto f = FindFrontiers(o, p);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_DOUBLE_EQ(f[0].position_m, 250.0);
}

// The tracker reuses its oldest snapshot and its classification scratch (no allocation per
// update): at every update its report is the bits of a fresh ClassifyFrontiers of its
// history, while queues appear, move, split, merge and clear (0 to 3 frontiers), and a
// copied tracker (the pipeline's backup, whose scratch starts empty) continues alike.
TEST(BottleneckTracker, ReusedStorageGivesTheFreshClassification) {
  FrontierOptions o;
  o.persistence_updates = 4;
  BottleneckTracker tr(o);
  auto profile = [](int u) {
    return Make(100.0, [u](double x) {
      const bool a = u % 7 != 6 && x >= 1000.0 + 40.0 * u && x <= 1500.0 + 40.0 * u;
      const bool b = u % 3 != 0 && x >= 3000.0 && x <= 3300.0 - 60.0 * (u % 4);
      const bool c = u > 8 && u < 14 && x >= 4500.0 - 150.0 * u && x <= 5200.0;
      return a || b || c ? kSlow : kFree;
    });
  };
  auto same = [](const BottleneckReport& a, const BottleneckReport& b) {
    ASSERT_EQ(a.frontiers.size(), b.frontiers.size());
    for (std::size_t i = 0; i < a.frontiers.size(); ++i) {
      EXPECT_EQ(a.frontiers[i].type, b.frontiers[i].type);
      EXPECT_EQ(a.frontiers[i].position_m, b.frontiers[i].position_m);
      EXPECT_EQ(a.frontiers[i].mean_position_m, b.frontiers[i].mean_position_m);
      EXPECT_EQ(a.frontiers[i].speed_mps, b.frontiers[i].speed_mps);
      EXPECT_EQ(a.frontiers[i].age_updates, b.frontiers[i].age_updates);
    }
    EXPECT_EQ(a.standing_bottleneck_m, b.standing_bottleneck_m);
  };
  std::size_t most = 0, standing = 0;
  for (int u = 0; u < 20; ++u) {
    const BottleneckReport& r = tr.Update(60.0 * u, profile(u));
    same(r, ClassifyFrontiers(o, tr.history()));
    most = std::max(most, r.frontiers.size());
    standing += r.standing_bottleneck_m.has_value();
    if (u == 10) {
      BottleneckTracker copy = tr;
      for (int w = 11; w < 15; ++w) {
        const BottleneckReport& rc = copy.Update(60.0 * w, profile(w));
        same(rc, ClassifyFrontiers(o, copy.history()));
      }
    }
  }
  EXPECT_GE(most, 2u);
  EXPECT_GT(standing, 0u);
}

TEST(BottleneckTracker, PersistentFrontierIsAStandingBottleneck) {
  FrontierOptions o;
  o.persistence_updates = 3;
  BottleneckTracker tr(o);
  // Head fixed at 4000 (frontier 4050, +-50 m jitter from the grid); the tail grows.
  const double heads[] = {4100.0, 4000.0, 4000.0, 4000.0};
  for (int k = 0; k < 4; ++k) {
    const BottleneckReport& r = tr.Update(60.0 * k, Queue(3500.0 - 200.0 * k, heads[k]));
    ASSERT_EQ(r.frontiers.size(), 1u);
    if (k < 2) {
      EXPECT_EQ(r.frontiers[0].type, FrontierType::kTransient) << k;
      EXPECT_FALSE(r.standing_bottleneck_m.has_value());
    } else {
      EXPECT_EQ(r.frontiers[0].type, FrontierType::kStanding) << k;
      ASSERT_TRUE(r.standing_bottleneck_m.has_value());
      EXPECT_NEAR(*r.standing_bottleneck_m, 4050.0, 50.0);
    }
  }
  EXPECT_DOUBLE_EQ(*tr.report().standing_bottleneck_m, 4050.0);  // last 3 at 4050
  EXPECT_EQ(tr.report().frontiers[0].age_updates, 3);
  EXPECT_EQ(tr.updates(), 4u);
}

TEST(BottleneckTracker, UpstreamMovingFrontierIsAShockwaveWithItsSpeed) {
  FrontierOptions o;
  o.persistence_updates = 4;
  BottleneckTracker tr(o);
  // Stop-and-go wave: 1 km slow blob whose head moves upstream at 5 m/s.
  for (int k = 0; k < 5; ++k) {
    const double head = 5000.0 - 5.0 * 60.0 * k;
    tr.Update(1000.0 + 60.0 * k, Queue(head - 1000.0, head));
  }
  const BottleneckReport& r = tr.report();
  ASSERT_EQ(r.frontiers.size(), 1u);
  EXPECT_EQ(r.frontiers[0].type, FrontierType::kShockwave);
  EXPECT_NEAR(r.frontiers[0].speed_mps, -5.0, 1e-9);
  EXPECT_DOUBLE_EQ(r.frontiers[0].position_m, 5000.0 - 1200.0 + 50.0);
  EXPECT_FALSE(r.standing_bottleneck_m.has_value());
}

TEST(BottleneckTracker, FreeFlowReportsNothing) {
  BottleneckTracker tr(FrontierOptions{});
  for (int k = 0; k < 5; ++k) {
    const BottleneckReport& r =
        tr.Update(30.0 * k, Make(250.0, [](double x) { return 27.0 + 0.0001 * x; }));
    EXPECT_TRUE(r.frontiers.empty());
    EXPECT_FALSE(r.standing_bottleneck_m.has_value());
  }
}

TEST(BottleneckTracker, ErraticOrDownstreamMovingFrontierIsTransient) {
  FrontierOptions o;
  o.persistence_updates = 3;
  BottleneckTracker tr(o);
  for (int k = 0; k < 3; ++k) {
    const double head = 2000.0 + 600.0 * k;  // moves downstream (queue discharging)
    tr.Update(60.0 * k, Queue(head - 500.0, head));
  }
  ASSERT_EQ(tr.report().frontiers.size(), 1u);
  EXPECT_EQ(tr.report().frontiers[0].type, FrontierType::kTransient);
  EXPECT_NEAR(tr.report().frontiers[0].speed_mps, 10.0, 1e-9);
}

TEST(BottleneckTracker, MostDownstreamStandingBottleneckIsReported) {
  BottleneckTracker tr(FrontierOptions{});
  for (int k = 0; k < 3; ++k) {
    tr.Update(60.0 * k, Make(100.0, [](double x) {
                return (x > 1000 && x <= 1500) || (x > 3000 && x <= 4000) ? kSlow : kFree;
              }));
  }
  const BottleneckReport& r = tr.report();
  ASSERT_EQ(r.frontiers.size(), 2u);
  EXPECT_EQ(r.frontiers[0].type, FrontierType::kStanding);
  EXPECT_EQ(r.frontiers[1].type, FrontierType::kStanding);
  EXPECT_DOUBLE_EQ(*r.standing_bottleneck_m, 4050.0);
}

TEST(IdentifyBottlenecks, StatelessMatchesTracker) {
  FrontierOptions o;
  BottleneckTracker tr(o);
  std::vector<TimedProfile> hist;
  for (int k = 0; k < 6; ++k) {
    const double head = k < 3 ? 4000.0 : 4000.0 - 300.0 * (k - 2);
    SpeedProfile p = Queue(head - 800.0, head);
    tr.Update(60.0 * k, p);
    hist.push_back({60.0 * k, p});
    const BottleneckReport r = IdentifyBottlenecks(o, hist);
    ASSERT_EQ(r.frontiers.size(), tr.report().frontiers.size());
    for (std::size_t i = 0; i < r.frontiers.size(); ++i) {
      EXPECT_EQ(r.frontiers[i].type, tr.report().frontiers[i].type);
      EXPECT_DOUBLE_EQ(r.frontiers[i].position_m, tr.report().frontiers[i].position_m);
      EXPECT_DOUBLE_EQ(r.frontiers[i].speed_mps, tr.report().frontiers[i].speed_mps);
    }
    EXPECT_EQ(r.standing_bottleneck_m, tr.report().standing_bottleneck_m);
  }
  // Standing at k = 2; then the head moves upstream at 5 m/s: by k = 5 a shockwave.
  EXPECT_EQ(tr.report().frontiers[0].type, FrontierType::kShockwave);
  EXPECT_TRUE(IdentifyBottlenecks(o, {}).frontiers.empty());
}

TEST(BottleneckTracker, RejectsNonIncreasingTimesAndBadOptions) {
  BottleneckTracker tr(FrontierOptions{});
  tr.Update(10.0, Queue(1000, 2000));
  EXPECT_THROW(tr.Update(10.0, Queue(1000, 2000)), InputError);
  EXPECT_THROW(tr.Update(5.0, Queue(1000, 2000)), InputError);
  tr.Reset();
  EXPECT_NO_THROW(tr.Update(5.0, Queue(1000, 2000)));
  std::vector<FrontierSnapshot> bad = {{10.0, {}}, {9.0, {}}};
  EXPECT_THROW(ClassifyFrontiers(FrontierOptions{}, bad), InputError);

  FrontierOptions o;
  o.persistence_updates = 1;
  EXPECT_THROW(BottleneckTracker{o}, InputError);
  o = FrontierOptions{};
  o.congested_speed_mps = -1.0;
  try {
    o.Validate("planner.bottleneck");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("planner.bottleneck.congested_speed_mps"),
              std::string::npos);
  }
  o = FrontierOptions{};
  o.standing_tolerance_m = std::nan("");
  EXPECT_THROW(o.Validate(), InputError);
  o = FrontierOptions{};
  o.max_match_distance_m = 0.0;
  EXPECT_THROW(o.Validate(), InputError);
}

}  // namespace
}  // namespace vsl::design
