#include "src/control/fusion.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "src/control/control_options.h"
#include "tests/control/test_planner.h"

namespace vsl::control {
namespace {

constexpr double kNow = 1700000000.0;

ControlOptions Corridor() {
  ControlOptions o;
  o.start_m = 0.0;
  o.end_m = 15000.0;
  o.grid_step_m = 100.0;
  o.lane_nums = {1, 2, 3};
  o.fusion_cell_m = 50.0;
  o.fusion_window_s = 60.0;
  return o;
}

design::SpeedProfile Segments() {
  std::vector<double> x, v;
  for (double p = 250.0; p < 15000.0; p += 500.0) {
    x.push_back(p);
    v.push_back(20.0 + (static_cast<int>(p) / 500) % 7);  // varied, knots off the cells
  }
  return design::SpeedProfile(x, v);
}

// One vehicle driving from x0 to x1 with 30 pings 2 s apart ending at `end_t`.
std::vector<Ping> Drive(const std::string& id, int lane, double x0, double x1, double mean_speed,
                        double end_t) {
  std::vector<Ping> out;
  for (int k = 0; k < 30; ++k) {
    Ping p;
    p.vehicle_id = id;
    p.lane = lane;
    p.time_s = end_t - 2.0 * (29 - k);
    p.position_m = x0 + (x1 - x0) * k / 29.0;
    p.speed_mps = mean_speed + (k % 2 == 0 ? 1.0 : -1.0);  // mean is mean_speed
    out.push_back(p);
  }
  return out;
}

TEST(FusionTest, WithoutPingsEveryLaneKeepsTheSegmentEstimate) {
  const design::SpeedProfile seg = Segments();
  std::vector<FusedLane> lanes;
  const FusionStats st = FuseLanes(Corridor(), seg, {}, kNow, &lanes);
  EXPECT_EQ(st.pings_used, 0u);
  ASSERT_EQ(lanes.size(), 3u);
  for (const auto& l : lanes) {
    EXPECT_EQ(l.x, seg.x());
    EXPECT_EQ(l.v, seg.v());
    EXPECT_EQ(l.cells_overridden, 0u);
  }
}

TEST(FusionTest, OverridesOnlyTheRightLaneAndSubSegment) {
  const ControlOptions o = Corridor();
  const design::SpeedProfile seg = Segments();
  // Lane label 2 (index 1), drove 5010 -> 5490 m: cells [5000, 5500).
  const std::vector<Ping> pings = Drive("av7", 2, 5010.0, 5490.0, 9.0, kNow - 1.0);
  std::vector<FusedLane> lanes;
  const FusionStats st = FuseLanes(o, seg, pings, kNow, &lanes);
  EXPECT_EQ(st.pings_used, 30u);
  EXPECT_EQ(st.vehicles, 1u);
  EXPECT_EQ(lanes[1].vehicles, 1u);
  EXPECT_EQ(lanes[1].cells_overridden, 10u);
  EXPECT_EQ(lanes[0].x, seg.x());
  EXPECT_EQ(lanes[2].x, seg.x());
  design::SpeedProfile fused(lanes[1].x, lanes[1].v);
  for (double x = 0.0; x <= 15000.0; x += 5.0) {
    if (x <= 5000.0 || x >= 5500.0) {
      EXPECT_DOUBLE_EQ(fused(x), seg(x)) << "x = " << x;
    } else if (x >= 5025.0 && x <= 5475.0) {
      EXPECT_DOUBLE_EQ(fused(x), 9.0) << "x = " << x;  // mean of the vehicle's pings
    }
  }

  // Through the planner: the same on the grid, and only lane 2 changes.
  class ConstPolicy : public BufferPolicy {
   public:
    const std::vector<double>& obs_positions_m() const override { return off_; }
    double rho_b_min() const override { return 0.1; }
    double rho_b_max() const override { return 0.2; }
    void Query(const float*, std::size_t b, double* r) override {
      for (std::size_t i = 0; i < b; ++i) r[i] = 0.15;
    }
    std::string Describe() const override { return "const"; }
    std::vector<double> off_{0.0};
  };
  TestPlanner sp(o, std::make_shared<ConstPolicy>());
  TseSnapshot s;
  s.time_s = kNow - 30.0;
  s.position_m = seg.x();
  s.speed_mps = seg.v();
  const Plan plan = sp.Update(s, pings, kNow);
  for (std::size_t i = 0; i < plan.grid_x.size(); ++i) {
    const double x = plan.grid_x[i];
    EXPECT_EQ(plan.lanes[0].fused_mps[i], plan.lanes[0].raw_mps[i]);
    EXPECT_EQ(plan.lanes[2].fused_mps[i], plan.lanes[2].raw_mps[i]);
    if (x > 5000.0 && x < 5500.0) {
      EXPECT_DOUBLE_EQ(plan.lanes[1].fused_mps[i], 9.0) << "x = " << x;
    } else {
      EXPECT_DOUBLE_EQ(plan.lanes[1].fused_mps[i], plan.lanes[1].raw_mps[i]) << "x = " << x;
    }
  }
  EXPECT_EQ(plan.lanes[1].fusion_vehicles, 1u);
  EXPECT_EQ(plan.lanes[0].fusion_vehicles, 0u);
  EXPECT_EQ(plan.lanes[0].smoothed_mps, plan.lanes[2].smoothed_mps);
  EXPECT_NE(plan.lanes[1].smoothed_mps, plan.lanes[0].smoothed_mps);
}

TEST(FusionTest, FiltersWindowCorridorAndLanesAndAveragesOverlaps) {
  const ControlOptions o = Corridor();
  const design::SpeedProfile seg = Segments();
  std::vector<Ping> pings = Drive("a", 1, 1000.0, 1240.0, 10.0, kNow);
  for (const Ping& p : Drive("b", 1, 1100.0, 1340.0, 20.0, kNow)) pings.push_back(p);
  Ping old = pings[0];
  old.time_s = kNow - 61.0;  // before the window
  old.speed_mps = 50.0;
  pings.push_back(old);
  Ping future = pings[0];
  future.time_s = kNow + 1.0;
  pings.push_back(future);
  Ping outside = pings[0];
  outside.position_m = 15001.0;
  pings.push_back(outside);
  Ping lane9 = pings[0];
  lane9.lane = 9;
  pings.push_back(lane9);
  std::vector<FusedLane> lanes;
  const FusionStats st = FuseLanes(o, seg, pings, kNow, &lanes);
  EXPECT_EQ(st.pings_used, 60u);
  EXPECT_EQ(st.pings_outside_window, 2u);
  EXPECT_EQ(st.pings_outside_corridor, 1u);
  EXPECT_EQ(st.pings_unknown_lane, 1u);
  EXPECT_EQ(st.vehicles, 2u);
  design::SpeedProfile fused(lanes[0].x, lanes[0].v);
  EXPECT_DOUBLE_EQ(fused(1025.0), 10.0);     // only a
  EXPECT_DOUBLE_EQ(fused(1175.0), 15.0);     // a and b: mean of the two vehicle means
  EXPECT_DOUBLE_EQ(fused(1325.0), 20.0);     // only b
  EXPECT_EQ(lanes[0].cells_overridden, 7u);  // [1000, 1350)
}

TEST(FusionTest, VehicleChangingLanesContributesToEachLane) {
  const design::SpeedProfile seg = Segments();
  std::vector<Ping> pings = Drive("a", 1, 2000.0, 2200.0, 12.0, kNow);
  for (std::size_t k = 15; k < pings.size(); ++k) pings[k].lane = 3;
  std::vector<FusedLane> lanes;
  FuseLanes(Corridor(), seg, pings, kNow, &lanes);
  EXPECT_EQ(lanes[0].vehicles, 1u);
  EXPECT_EQ(lanes[1].vehicles, 0u);
  EXPECT_EQ(lanes[2].vehicles, 1u);
}

// The cell means add the vehicles' speeds in a fixed group order (lane, id hash, id), not in
// the order vehicles first appear: reversing the vehicles and interleaving their pings
// gives the same bits. Many overlapping vehicles, so that a cell sums dozens of speeds
// whose rounding depends on the order, and the grouping table probes and grows.
TEST(FusionTest, ResultDoesNotDependOnTheOrderOfVehicles) {
  const design::SpeedProfile seg = Segments();
  std::vector<std::vector<Ping>> drives;
  for (int i = 0; i < 60; ++i)
    drives.push_back(Drive("veh" + std::to_string(i), 1 + i % 2, 1000.0 + 37.0 * i,
                           4000.0 + 23.0 * i, 10.1 + 0.37 * i, kNow));
  std::vector<Ping> blocked, interleaved;
  for (const auto& d : drives) blocked.insert(blocked.end(), d.begin(), d.end());
  for (std::size_t k = 0; k < drives[0].size(); ++k)
    for (std::size_t i = drives.size(); i-- > 0;) interleaved.push_back(drives[i][k]);
  std::vector<FusedLane> a, b;
  FusionScratch scratch;
  const FusionStats sa = FuseLanes(Corridor(), seg, blocked, kNow, &a);
  const FusionStats sb = FuseLanes(Corridor(), seg, interleaved, kNow, &b, &scratch);
  EXPECT_EQ(sa.vehicles, 60u);
  EXPECT_EQ(sb.vehicles, 60u);
  EXPECT_EQ(sa.pings_used, sb.pings_used);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t l = 0; l < a.size(); ++l) {
    EXPECT_EQ(a[l].vehicles, b[l].vehicles);
    EXPECT_EQ(a[l].x, b[l].x);
    EXPECT_EQ(a[l].v, b[l].v);  // exact: same summation order
  }
  // The scratch reused by a second call changes nothing either.
  std::vector<FusedLane> c;
  FuseLanes(Corridor(), seg, blocked, kNow, &c, &scratch);
  for (std::size_t l = 0; l < a.size(); ++l) EXPECT_EQ(a[l].v, c[l].v);
}

// Issue 27, the density channel: a gap ping fuses into the density it implies over the
// cells its vehicle drove; cells without AVs have none (NaN: the pipeline takes the FD).
// Issue 29: pings hold keys, not strings. The fused profile is bit for bit the one of the
// string-id rule it replaced: groups by (lane, id), cell sums in (lane, FNV-1a(id), id)
// order, each group's speeds in ping order (a reference written out here).
TEST(FusionTest, KeysFuseExactlyAsTheStringIdsDid) {
  const ControlOptions o = Corridor();
  std::vector<Ping> pings;
  std::vector<std::string> ids;
  for (int v = 0; v < 40; ++v) {
    const std::string id = v % 3 == 0 ? std::to_string(v * 37) : "veh." + std::to_string(v);
    const double x0 = 300.0 + 331.7 * v, mean = 8.0 + 0.613 * (v % 11);
    for (const Ping& p : Drive(id, 1 + v % 2, x0, x0 + 900.0 + 13.1 * v, mean, kNow)) {
      pings.push_back(p);
      ids.push_back(id);
    }
  }
  // Interleave the vehicles as the env does (one ping of each per instant).
  std::vector<Ping> mixed;
  std::vector<std::string> mixed_ids;
  for (std::size_t k = 0; k < 30; ++k)
    for (std::size_t v = 0; v < 40; ++v) {
      mixed.push_back(pings[v * 30 + k]);
      mixed_ids.push_back(ids[v * 30 + k]);
    }
  std::vector<FusedLane> lanes;
  FuseLanes(o, Segments(), mixed, kNow, &lanes);
  // The reference: per lane, groups (FNV of the string, string, speed sum in ping order, extent).
  struct G {
    uint64_t h;
    std::string id;
    double s = 0.0, lo = 0.0, hi = 0.0;
    std::size_t n = 0;
  };
  for (std::size_t li = 0; li < o.lane_nums.size(); ++li) {
    std::vector<G> groups;
    for (std::size_t i = 0; i < mixed.size(); ++i) {
      const Ping& p = mixed[i];
      if (p.lane != o.lane_nums[li]) continue;
      auto it = std::find_if(groups.begin(), groups.end(),
                             [&](const G& g) { return g.id == mixed_ids[i]; });
      if (it == groups.end()) {
        groups.push_back(
            {VehicleKey(mixed_ids[i]).value(), mixed_ids[i], 0.0, p.position_m, p.position_m, 0});
        it = groups.end() - 1;
      }
      it->s += p.speed_mps;
      it->lo = std::min(it->lo, p.position_m);
      it->hi = std::max(it->hi, p.position_m);
      ++it->n;
    }
    std::sort(groups.begin(), groups.end(),
              [](const G& a, const G& b) { return a.h != b.h ? a.h < b.h : a.id < b.id; });
    std::vector<double> sum(300, 0.0), count(300, 0.0);
    for (const G& g : groups)
      for (std::size_t k = FusionCellOf(o, g.lo); k <= FusionCellOf(o, g.hi); ++k) {
        sum[k] += g.s / static_cast<double>(g.n);
        count[k] += 1.0;
      }
    const FusedLane& L = lanes[li];
    std::size_t checked = 0;
    for (std::size_t q = 0; q < L.x.size(); ++q) {
      const double c = (L.x[q] - o.start_m) / o.fusion_cell_m;
      if (c != std::floor(c) + 0.5) continue;  // a cell centre: an observed knot
      const std::size_t k = static_cast<std::size_t>(std::floor(c));
      ASSERT_GT(count[k], 0.0) << "lane " << li << " cell " << k;
      EXPECT_EQ(L.v[q], sum[k] / count[k]) << "lane " << li << " cell " << k;  // same bits
      ++checked;
    }
    EXPECT_EQ(L.vehicles, groups.size());
    if (li < 2) {
      EXPECT_GT(checked, 100u);
    }
  }
}

// The lane index is reused while consecutive pings share a lane (GroupPings): pings whose
// lane changes from one ping to the next (known lanes and an unknown one interleaved)
// fuse to the bits of the same pings with each lane's run contiguous (a stable partition
// by lane keeps every group's ping order), with the same counts.
TEST(FusionTest, InterleavedLanesFuseAsContiguousLanes) {
  const ControlOptions o = Corridor();
  std::vector<std::vector<Ping>> per_vehicle;
  for (int v = 0; v < 6; ++v)
    per_vehicle.push_back(Drive("w" + std::to_string(v), v < 5 ? 1 + v % 3 : 9, 800.0 + 900.0 * v,
                                2000.0 + 900.0 * v, 12.0 + v, kNow));
  std::vector<Ping> interleaved;  // ping k of every vehicle, then ping k + 1: lanes alternate
  for (int k = 0; k < 30; ++k)
    for (const std::vector<Ping>& d : per_vehicle) interleaved.push_back(d[k]);
  std::vector<Ping> contiguous = interleaved;
  std::stable_sort(contiguous.begin(), contiguous.end(),
                   [](const Ping& a, const Ping& b) { return a.lane < b.lane; });
  FusionScratch scratch;
  std::vector<FusedLane> a, b;
  const FusionStats sa = FuseLanes(o, Segments(), interleaved, kNow, &a, &scratch);
  const FusionStats sb = FuseLanes(o, Segments(), contiguous, kNow, &b);
  EXPECT_EQ(sa.pings_used, 150u);
  EXPECT_EQ(sa.pings_unknown_lane, 30u);
  EXPECT_EQ(sb.pings_used, sa.pings_used);
  EXPECT_EQ(sb.pings_unknown_lane, sa.pings_unknown_lane);
  EXPECT_EQ(sb.vehicles, sa.vehicles);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t l = 0; l < a.size(); ++l) {
    EXPECT_GT(a[l].vehicles, 0u);
    EXPECT_EQ(a[l].x, b[l].x);  // exact: the same doubles
    EXPECT_EQ(a[l].v, b[l].v);
  }
}

// The pipeline keeps one FusionScratch: a table slot of an earlier call is empty in the
// next (generations), whether the ping count keeps the table's size or changes it.
TEST(FusionTest, AReusedScratchGivesTheFreshResult) {
  const ControlOptions o = Corridor();
  std::vector<std::vector<Ping>> sets(4);
  for (int v = 0; v < 12; ++v)
    for (const Ping& p : Drive("v" + std::to_string(v), 1 + v % 3, 500.0 + 700.0 * v,
                               1700.0 + 700.0 * v, 10.0 + v, kNow)) {
      sets[0].push_back(p);
      if (v % 2 == 0) sets[1].push_back(p);  // other vehicles, the same table size (512)
      if (v < 2) sets[2].push_back(p);       // a smaller table
    }
  sets[3] = sets[0];
  for (Ping& p : sets[3]) p.vehicle_id = VehicleKey::OfNumber(p.lane * 1000 + 7);
  FusionScratch scratch;
  for (int round = 0; round < 2; ++round)
    for (const std::vector<Ping>& pings : sets) {
      std::vector<FusedLane> reused, fresh;
      const FusionStats a = FuseLanes(o, Segments(), pings, kNow, &reused, &scratch);
      const FusionStats b = FuseLanes(o, Segments(), pings, kNow, &fresh);
      EXPECT_EQ(a.vehicles, b.vehicles);
      ASSERT_EQ(reused.size(), fresh.size());
      for (std::size_t l = 0; l < fresh.size(); ++l) {
        EXPECT_EQ(reused[l].x, fresh[l].x);
        EXPECT_EQ(reused[l].v, fresh[l].v);
        EXPECT_EQ(reused[l].vehicles, fresh[l].vehicles);
      }
    }
}

// The env's windows slide: most groups are the last call's vehicles, whose order the
// next call starts from (SortGroups), and some enter and leave. Each call must give the
// fresh scratch's result (a fresh scratch sorts every group), lanes mixed or not.
TEST(FusionTest, ASlidingWindowGivesTheFreshOrder) {
  const ControlOptions o = Corridor();
  FusionScratch scratch;
  for (int c = 0; c < 8; ++c) {
    const double now = kNow + 60.0 * c;
    std::vector<Ping> pings;
    for (int j = 0; j <= 4; ++j)
      for (int v = 20 * c; v < 20 * c + 100; ++v) {
        Ping p;
        p.vehicle_id = VehicleKey::OfNumber(v);
        p.lane = c < 4 ? 1 : 1 + v % 2;
        p.time_s = now - 60.0 + 15.0 * j;
        p.position_m = std::fmod(37.0 * v, 14000.0) + 20.0 * (15 * j + 60 * c);
        p.speed_mps = 9.0 + 0.37 * (v % 17) + 0.1 * j;
        pings.push_back(p);
      }
    std::vector<FusedLane> reused, fresh;
    FuseLanes(o, Segments(), pings, now, &reused, &scratch);
    FuseLanes(o, Segments(), pings, now, &fresh);
    ASSERT_EQ(reused.size(), fresh.size());
    for (std::size_t l = 0; l < fresh.size(); ++l) {
      EXPECT_EQ(reused[l].vehicles, fresh[l].vehicles) << "call " << c << " lane " << l;
      EXPECT_EQ(reused[l].x, fresh[l].x) << "call " << c << " lane " << l;
      EXPECT_EQ(reused[l].v, fresh[l].v) << "call " << c << " lane " << l;
    }
  }
}

TEST(FusionTest, GapPingsFuseIntoTheDensityTheyImply) {
  ControlOptions o = Corridor();
  o.density_channel = true;
  o.vehicle_length_m = 5.0;
  o.lanes_per_profile = 1.0;
  std::vector<Ping> pings = Drive("av1", 1, 1000.0, 1900.0, 15.0, kNow);
  for (std::size_t k = 0; k < pings.size(); ++k) pings[k].gap_m = k % 2 == 0 ? 20.0 : 30.0;
  // A second vehicle over part of the same stretch, without a leader in range.
  const std::vector<Ping> other = Drive("av2", 1, 1500.0, 2500.0, 15.0, kNow);
  pings.insert(pings.end(), other.begin(), other.end());
  std::vector<FusedLane> lanes;
  FuseLanes(o, Segments(), pings, kNow, &lanes);
  ASSERT_EQ(lanes[0].cell_density.size(), 300u);
  // The mean of the implied densities 1 / (20 + 5) and 1 / (30 + 5), on av1's cells only.
  const double k = 0.5 * (1.0 / 25.0 + 1.0 / 35.0);
  for (std::size_t c = 0; c < 300; ++c) {
    const double x = 50.0 * c + 25.0;
    if (x > 1000.0 && x < 1900.0) {
      EXPECT_DOUBLE_EQ(lanes[0].cell_density[c], k) << c;
    } else if (x < 950.0 || x > 1950.0) {
      EXPECT_TRUE(std::isnan(lanes[0].cell_density[c])) << c;
    }
  }
  for (std::size_t c = 0; c < 300; ++c) EXPECT_TRUE(std::isnan(lanes[1].cell_density[c]));
  EXPECT_DOUBLE_EQ(DensityOfGap(o, 20.0), 0.04);
  // Off (the default): no density per cell, and the speeds are the same.
  std::vector<FusedLane> off;
  FuseLanes(Corridor(), Segments(), pings, kNow, &off);
  EXPECT_TRUE(off[0].cell_density.empty());
  EXPECT_EQ(off[0].x, lanes[0].x);
  EXPECT_EQ(off[0].v, lanes[0].v);
}

// Issue 27 item 1, the count channel: AV pings per segment scaled by the penetration rate
// fuse into the density they imply, k = n / (M L p) (fusion.h); a gap read takes
// precedence in its cells; a segment without AV pings keeps NaN (the pipeline's FD).
TEST(FusionTest, PenetrationScaledCountsFuseIntoTheDensityTheyImply) {
  ControlOptions o = Corridor();
  o.density_channel = true;
  o.count_penetration = 0.05;
  // M = 4 ping instants, 15 s apart; positions per instant.
  auto av = [](const std::string& id, int lane, std::vector<double> xs, double gap) {
    std::vector<Ping> out;
    for (std::size_t k = 0; k < xs.size(); ++k) {
      Ping p;
      p.vehicle_id = id;
      p.lane = lane;
      p.time_s = kNow - 15.0 * static_cast<double>(xs.size() - 1 - k);
      p.position_m = xs[k];
      p.speed_mps = 10.0;
      p.gap_m = gap;
      out.push_back(p);
    }
    return out;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Ping> pings;
  // Segment [1000, 1500) m (knot 1250): two AVs, four pings each: n = 8.
  for (const auto& v :
       {av("a", 1, {1100, 1150, 1200, 1250}, nan), av("b", 1, {1300, 1320, 1340, 1360}, nan),
        // [1500, 2000) and [2000, 2500): two pings each.
        av("c", 1, {1800, 1900, 2100, 2200}, nan),
        // Lane 2, at the same instants, with a gap read: 1 / (15 + 5).
        av("d", 2, {5100, 5110, 5120, 5130}, 15.0)})
    pings.insert(pings.end(), v.begin(), v.end());
  std::vector<FusedLane> lanes;
  FuseLanes(o, Segments(), pings, kNow, &lanes);
  ASSERT_EQ(lanes[0].cell_density.size(), 300u);
  for (std::size_t c = 0; c < 300; ++c) {
    const double x = 50.0 * static_cast<double>(c) + 25.0;
    if (x >= 1000.0 && x < 1500.0) {
      EXPECT_DOUBLE_EQ(lanes[0].cell_density[c], 8.0 / (4.0 * 500.0 * 0.05)) << c;
    } else if (x >= 1500.0 && x < 2500.0) {
      EXPECT_DOUBLE_EQ(lanes[0].cell_density[c], 2.0 / (4.0 * 500.0 * 0.05)) << c;
    } else {
      EXPECT_TRUE(std::isnan(lanes[0].cell_density[c])) << c;  // no AVs: the FD
    }
  }
  // Lane 2: the gap's density in the cell d drove, its count elsewhere in [5000, 5500).
  const std::vector<double>& k2 = lanes[1].cell_density;
  EXPECT_DOUBLE_EQ(k2[102], 1.0 / 20.0);
  EXPECT_DOUBLE_EQ(k2[100], 4.0 / (4.0 * 500.0 * 0.05));
  EXPECT_DOUBLE_EQ(k2[109], 4.0 / (4.0 * 500.0 * 0.05));
  EXPECT_TRUE(std::isnan(k2[110]));
  for (std::size_t c = 0; c < 300; ++c) EXPECT_TRUE(std::isnan(lanes[2].cell_density[c]));
  // Off (0, the default): the gaps alone, the speeds the same.
  o.count_penetration = 0.0;
  std::vector<FusedLane> off;
  FuseLanes(o, Segments(), pings, kNow, &off);
  EXPECT_TRUE(std::isnan(off[0].cell_density[25]));
  EXPECT_DOUBLE_EQ(off[1].cell_density[102], 1.0 / 20.0);
  EXPECT_TRUE(std::isnan(off[1].cell_density[100]));
  EXPECT_EQ(off[0].v, lanes[0].v);
}

TEST(FusionTest, CountPenetrationIsValidated) {
  ControlOptions o = Corridor();
  o.count_penetration = 0.04;
  try {
    o.Validate();
    FAIL() << "count_penetration without density_channel validated";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("count_penetration"), std::string::npos) << e.what();
  }
  o.density_channel = true;
  EXPECT_NO_THROW(o.Validate());
  o.count_penetration = 1.5;
  EXPECT_THROW(o.Validate(), std::exception);
}

}  // namespace
}  // namespace vsl::control
