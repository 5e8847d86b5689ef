#include "src/control/fusion.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "src/control/control_options.h"

namespace vsl::control {

namespace {

// FNV-1a, 64 bit (Fowler, Noll, Vo): a portable hash, so that the group order (and the
// floating-point sums that follow it) is the same on every platform.
uint64_t Fnv1a(const std::string& s) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

std::size_t FusionCells(const ControlOptions& opts) {
  return std::max<std::size_t>(
      1, static_cast<std::size_t>(std::ceil(opts.length_m() / opts.fusion_cell_m - 1e-9)));
}

}  // namespace

double DensityOfGap(const ControlOptions& opts, double gap_m) {
  return opts.lanes_per_profile / (gap_m + opts.vehicle_length_m);
}

std::size_t FusionCellOf(const ControlOptions& opts, double x) {
  const double k = std::floor((x - opts.start_m) / opts.fusion_cell_m);
  return std::min(FusionCells(opts) - 1, static_cast<std::size_t>(std::max(0.0, k)));
}

FusionStats FuseLanes(const ControlOptions& opts, const design::SpeedProfile& segment,
                      const std::vector<Ping>& pings, double now, std::vector<FusedLane>* lanes,
                      FusionScratch* scratch) {
  FusionScratch local;
  FusionScratch& sc = scratch != nullptr ? *scratch : local;
  FusionStats st;
  const std::size_t nl = opts.lane_nums.size();
  lanes->resize(nl);
  const double c = opts.fusion_cell_m;
  const std::size_t ncells = FusionCells(opts);
  auto cell_of = [&](double x) { return FusionCellOf(opts, x); };
  const bool gaps = opts.density_channel;
  const bool counts = gaps && opts.count_penetration > 0.0;
  auto cell_lo = [&](std::size_t k) { return opts.start_m + c * static_cast<double>(k); };
  auto cell_hi = [&](std::size_t k) {
    return k + 1 == ncells ? opts.end_m : opts.start_m + c * static_cast<double>(k + 1);
  };

  // Usable pings, grouped by (lane, vehicle) through a hash table; a group sums its speeds
  // in ping order, which is the order the (lane, hash, id, ping) sort gave.
  std::vector<FusionScratch::Group>& groups = sc.groups;
  std::vector<std::size_t>& slots = sc.slots;
  groups.clear();
  std::size_t cap = 16;
  while (cap < 2 * pings.size()) cap *= 2;
  slots.assign(cap, 0);
  sc.count_lane.clear();
  sc.count_x.clear();
  sc.count_t.clear();
  for (std::size_t i = 0; i < pings.size(); ++i) {
    const Ping& p = pings[i];
    if (!(p.time_s >= now - opts.fusion_window_s && p.time_s <= now)) {
      ++st.pings_outside_window;
      continue;
    }
    if (!(p.position_m >= opts.start_m && p.position_m <= opts.end_m)) {
      ++st.pings_outside_corridor;
      continue;
    }
    const auto it = std::find(opts.lane_nums.begin(), opts.lane_nums.end(), p.lane);
    if (it == opts.lane_nums.end()) {
      ++st.pings_unknown_lane;
      continue;
    }
    ++st.pings_used;
    const std::size_t li = static_cast<std::size_t>(it - opts.lane_nums.begin());
    if (counts) {
      sc.count_lane.push_back(li);
      sc.count_x.push_back(p.position_m);
      sc.count_t.push_back(p.time_s);
    }
    const uint64_t h = Fnv1a(p.vehicle_id);
    std::size_t slot = static_cast<std::size_t>(h ^ (h >> 32) ^ li) & (cap - 1);
    while (slots[slot] != 0) {
      const FusionScratch::Group& q = groups[slots[slot] - 1];
      if (q.lane == li && q.id_hash == h && pings[q.first_ping].vehicle_id == p.vehicle_id) break;
      slot = (slot + 1) & (cap - 1);
    }
    if (slots[slot] == 0) {
      groups.push_back({li, i, 0, h, 0.0, p.position_m, p.position_m});
      slots[slot] = groups.size();
    }
    FusionScratch::Group& q = groups[slots[slot] - 1];
    q.s += p.speed_mps;
    if (gaps && std::isfinite(p.gap_m)) {
      q.ks += DensityOfGap(opts, p.gap_m);
      ++q.kn;
    }
    q.lo = std::min(q.lo, p.position_m);
    q.hi = std::max(q.hi, p.position_m);
    ++q.n;
  }
  // Groups in (lane, hash, id) order: the cell sums below add in this order. The string
  // compare only breaks a hash tie (a collision).
  std::vector<FusionScratch::Key>& order = sc.order;
  order.resize(groups.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = {groups[k].lane, groups[k].id_hash, k};
  std::sort(order.begin(), order.end(),
            [&](const FusionScratch::Key& a, const FusionScratch::Key& b) {
              if (a.lane != b.lane) return a.lane < b.lane;
              if (a.id_hash != b.id_hash) return a.id_hash < b.id_hash;
              return pings[groups[a.group].first_ping].vehicle_id <
                     pings[groups[b.group].first_ping].vehicle_id;
            });

  std::vector<double>& sum = sc.sum;
  std::vector<double>& count = sc.count;
  std::vector<double>& ksum = sc.ksum;
  std::vector<double>& kcount = sc.kcount;
  sum.resize(ncells);
  count.resize(ncells);
  if (gaps) {
    ksum.resize(ncells);
    kcount.resize(ncells);
  }
  // The count channel (header): segment edges, the pings per (lane, segment), the instants M.
  const std::vector<double>& sx = segment.x();
  const std::size_t nseg = sx.size();
  std::vector<double>& edges = sc.seg_edges;
  std::vector<double>& seg_count = sc.seg_count;
  double instants = 0.0;
  auto seg_of = [&](double x) {
    return static_cast<std::size_t>(std::upper_bound(edges.begin() + 1, edges.end() - 1, x) -
                                    (edges.begin() + 1));
  };
  if (counts && nseg > 0) {
    edges.resize(nseg + 1);
    edges.front() = opts.start_m;
    edges.back() = opts.end_m;
    for (std::size_t i = 1; i < nseg; ++i) edges[i] = 0.5 * (sx[i - 1] + sx[i]);
    seg_count.assign(nl * nseg, 0.0);
    for (std::size_t i = 0; i < sc.count_x.size(); ++i)
      seg_count[sc.count_lane[i] * nseg + seg_of(sc.count_x[i])] += 1.0;
    std::sort(sc.count_t.begin(), sc.count_t.end());
    instants =
        static_cast<double>(std::unique(sc.count_t.begin(), sc.count_t.end()) - sc.count_t.begin());
  }
  std::size_t g = 0;
  for (std::size_t li = 0; li < nl; ++li) {
    FusedLane& lane = (*lanes)[li];
    lane.vehicles = 0;
    lane.cells_overridden = 0;
    std::fill(sum.begin(), sum.end(), 0.0);
    std::fill(count.begin(), count.end(), 0.0);
    if (gaps) {
      std::fill(ksum.begin(), ksum.end(), 0.0);
      std::fill(kcount.begin(), kcount.end(), 0.0);
    }
    for (; g < order.size() && order[g].lane == li; ++g) {
      const FusionScratch::Group& q = groups[order[g].group];
      const double u = q.s / static_cast<double>(q.n);
      const double kq = q.kn > 0 ? q.ks / static_cast<double>(q.kn) : 0.0;
      for (std::size_t k = cell_of(q.lo), kb = cell_of(q.hi); k <= kb; ++k) {
        sum[k] += u;
        count[k] += 1.0;
        if (q.kn > 0) {
          ksum[k] += kq;
          kcount[k] += 1.0;
        }
      }
      ++lane.vehicles;
    }
    st.vehicles += lane.vehicles;
    if (gaps) {
      lane.cell_density.resize(ncells);
      for (std::size_t k = 0; k < ncells; ++k)
        lane.cell_density[k] =
            kcount[k] > 0.0 ? ksum[k] / kcount[k] : std::numeric_limits<double>::quiet_NaN();
      if (instants > 0.0)
        for (std::size_t k = 0; k < ncells; ++k) {
          if (std::isfinite(lane.cell_density[k])) continue;  // a gap was read here
          const std::size_t sg = seg_of(0.5 * (cell_lo(k) + cell_hi(k)));
          const double n = seg_count[li * nseg + sg], len = edges[sg + 1] - edges[sg];
          if (n > 0.0 && len > 0.0)
            lane.cell_density[k] = n / (instants * len * opts.count_penetration);
        }
    } else {
      lane.cell_density.clear();
    }

    const std::vector<double>& sv = segment.v();
    lane.x.clear();
    lane.v.clear();
    if (lane.vehicles == 0) {  // no observation: the segment estimate itself
      lane.x.assign(sx.begin(), sx.end());
      lane.v.assign(sv.begin(), sv.end());
      continue;
    }
    std::size_t j = 0;  // next segment knot
    std::size_t k = 0;
    while (k < ncells) {
      if (count[k] == 0.0) {
        ++k;
        continue;
      }
      std::size_t kb = k;
      while (kb + 1 < ncells && count[kb + 1] > 0.0) ++kb;
      const double a = cell_lo(k), b = cell_hi(kb);
      while (j < sx.size() && sx[j] < a) {
        lane.x.push_back(sx[j]);
        lane.v.push_back(sv[j]);
        ++j;
      }
      lane.x.push_back(a);
      lane.v.push_back(segment(a));
      for (std::size_t q = k; q <= kb; ++q) {
        lane.x.push_back(0.5 * (cell_lo(q) + cell_hi(q)));
        lane.v.push_back(sum[q] / count[q]);
        ++lane.cells_overridden;
      }
      lane.x.push_back(b);
      lane.v.push_back(segment(b));
      while (j < sx.size() && sx[j] <= b) ++j;
      k = kb + 1;
    }
    for (; j < sx.size(); ++j) {
      lane.x.push_back(sx[j]);
      lane.v.push_back(sv[j]);
    }
  }
  return st;
}

}  // namespace vsl::control
