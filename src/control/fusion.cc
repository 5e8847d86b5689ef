#include "src/control/fusion.h"

#include <algorithm>
#include <cmath>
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

}  // namespace

FusionStats FuseLanes(const ControlOptions& opts, const design::SpeedProfile& segment,
                      const std::vector<Ping>& pings, double now, std::vector<FusedLane>* lanes,
                      FusionScratch* scratch) {
  FusionScratch local;
  FusionScratch& sc = scratch != nullptr ? *scratch : local;
  FusionStats st;
  const std::size_t nl = opts.lane_nums.size();
  lanes->resize(nl);
  const double c = opts.fusion_cell_m;
  const std::size_t ncells =
      std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(opts.length_m() / c - 1e-9)));
  auto cell_of = [&](double x) {
    const double k = std::floor((x - opts.start_m) / c);
    return std::min(ncells - 1, static_cast<std::size_t>(std::max(0.0, k)));
  };
  auto cell_lo = [&](std::size_t k) { return opts.start_m + c * static_cast<double>(k); };
  auto cell_hi = [&](std::size_t k) {
    return k + 1 == ncells ? opts.end_m : opts.start_m + c * static_cast<double>(k + 1);
  };

  // Usable pings, as (lane index, ping index, id hash), grouped by (lane, vehicle).
  std::vector<FusionScratch::Use>& use = sc.use;
  use.clear();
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
    use.push_back({static_cast<std::size_t>(it - opts.lane_nums.begin()), i, Fnv1a(p.vehicle_id)});
  }
  st.pings_used = use.size();
  // The string compare only breaks a hash tie (the same vehicle, or a collision).
  std::sort(use.begin(), use.end(), [&](const FusionScratch::Use& a, const FusionScratch::Use& b) {
    if (a.lane != b.lane) return a.lane < b.lane;
    if (a.id_hash != b.id_hash) return a.id_hash < b.id_hash;
    const int cmp = pings[a.ping].vehicle_id.compare(pings[b.ping].vehicle_id);
    return cmp != 0 ? cmp < 0 : a.ping < b.ping;
  });

  std::vector<double>& sum = sc.sum;
  std::vector<double>& count = sc.count;
  sum.resize(ncells);
  count.resize(ncells);
  std::size_t g = 0;
  for (std::size_t li = 0; li < nl; ++li) {
    FusedLane& lane = (*lanes)[li];
    lane.vehicles = 0;
    lane.cells_overridden = 0;
    std::fill(sum.begin(), sum.end(), 0.0);
    std::fill(count.begin(), count.end(), 0.0);
    while (g < use.size() && use[g].lane == li) {
      // One (lane, vehicle) group: [g, e).
      std::size_t e = g;
      double s = 0.0, lo = pings[use[g].ping].position_m, hi = lo;
      while (e < use.size() && use[e].lane == li && use[e].id_hash == use[g].id_hash &&
             pings[use[e].ping].vehicle_id == pings[use[g].ping].vehicle_id) {
        const Ping& p = pings[use[e].ping];
        s += p.speed_mps;
        lo = std::min(lo, p.position_m);
        hi = std::max(hi, p.position_m);
        ++e;
      }
      const double u = s / static_cast<double>(e - g);
      for (std::size_t k = cell_of(lo); k <= cell_of(hi); ++k) {
        sum[k] += u;
        count[k] += 1.0;
      }
      ++lane.vehicles;
      g = e;
    }
    st.vehicles += lane.vehicles;

    const std::vector<double>& sx = segment.x();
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
