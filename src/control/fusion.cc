#include "src/control/fusion.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "src/control/control_options.h"

namespace vsl::control {

namespace {

std::size_t FusionCells(const ControlOptions& opts) {
  return std::max<std::size_t>(
      1, static_cast<std::size_t>(std::ceil(opts.length_m() / opts.fusion_cell_m - 1e-9)));
}

// The fusion cell of x, given ncells = FusionCells(opts) (computed once by the callers that
// look up many positions).
std::size_t CellOf(const ControlOptions& opts, std::size_t ncells, double x) {
  const double k = std::floor((x - opts.start_m) / opts.fusion_cell_m);
  return std::min(ncells - 1, static_cast<std::size_t>(std::max(0.0, k)));
}

}  // namespace

double DensityOfGap(const ControlOptions& opts, double gap_m) {
  return opts.lanes_per_profile / (gap_m + opts.vehicle_length_m);
}

std::size_t FusionCellOf(const ControlOptions& opts, double x) {
  return CellOf(opts, FusionCells(opts), x);
}

namespace {

// A slot of the group table (FusionScratch::slots): the call's generation in the high
// half, the group's index in the low half.
constexpr uint64_t kSlotIndex = 0xffffffff;
constexpr uint64_t kSlotGeneration = ~kSlotIndex;

// Usable pings, grouped by (lane, vehicle) through a hash table; a group sums its speeds
// in ping order. Counts the pings left out into *st. The groups are written into storage
// kept at the largest ping count seen (sc.groups; sc.ngroups of them are this call's), so
// that a new group is a store, not a push_back.
void GroupPings(const ControlOptions& opts, const std::vector<Ping>& pings, double now,
                FusionScratch& sc, FusionStats* st) {
  const bool gaps = opts.density_channel;
  const bool counts = gaps && opts.count_penetration > 0.0;
  std::vector<FusionScratch::Group>& groups = sc.groups;
  std::vector<uint64_t>& slots = sc.slots;
  if (groups.size() < pings.size()) groups.resize(pings.size());
  std::size_t ng = 0;
  std::size_t cap = 16;
  while (cap < 2 * pings.size()) cap *= 2;
  // A slot is taken in this call when its high half is this call's generation, so the
  // table is cleared only when it is resized or the generation wraps.
  if (slots.size() != cap || ++sc.generation == 0) {
    slots.assign(cap, 0);
    sc.generation = 1;
  }
  const uint64_t gen = uint64_t{sc.generation} << 32;
  sc.count_lane.clear();
  sc.count_x.clear();
  sc.count_t.clear();
  const double t_lo = now - opts.fusion_window_s;
  // The lane index of the previous ping's lane, reused while the lane repeats (the same
  // index std::find gives).
  int last_lane = 0;
  std::size_t last_li = opts.lane_nums.size();  // none yet
  for (std::size_t i = 0; i < pings.size(); ++i) {
    const Ping& p = pings[i];
    if (!(p.time_s >= t_lo && p.time_s <= now)) {
      ++st->pings_outside_window;
      continue;
    }
    if (!(p.position_m >= opts.start_m && p.position_m <= opts.end_m)) {
      ++st->pings_outside_corridor;
      continue;
    }
    if (last_li == opts.lane_nums.size() || p.lane != last_lane) {
      const auto it = std::find(opts.lane_nums.begin(), opts.lane_nums.end(), p.lane);
      if (it == opts.lane_nums.end()) {
        ++st->pings_unknown_lane;
        continue;
      }
      last_lane = p.lane;
      last_li = static_cast<std::size_t>(it - opts.lane_nums.begin());
    }
    ++st->pings_used;
    const std::size_t li = last_li;
    if (counts) {
      sc.count_lane.push_back(li);
      sc.count_x.push_back(p.position_m);
      sc.count_t.push_back(p.time_s);
    }
    // One vehicle is one key (VehicleKey, tse.h): the key alone identifies the group.
    const uint64_t h = p.vehicle_id.value();
    std::size_t slot = static_cast<std::size_t>(h ^ (h >> 32) ^ li) & (cap - 1);
    while ((slots[slot] & kSlotGeneration) == gen) {
      const FusionScratch::Group& q = groups[slots[slot] & kSlotIndex];
      if (q.lane == li && q.id_hash == h) break;
      slot = (slot + 1) & (cap - 1);
    }
    if ((slots[slot] & kSlotGeneration) != gen) {
      groups[ng] = {li, 0, h, 0.0, p.position_m, p.position_m};
      slots[slot] = gen | ng;
      ++ng;
    }
    FusionScratch::Group& q = groups[slots[slot] & kSlotIndex];
    q.s += p.speed_mps;
    if (gaps && std::isfinite(p.gap_m)) {
      q.ks += DensityOfGap(opts, p.gap_m);
      ++q.kn;
    }
    q.lo = std::min(q.lo, p.position_m);
    q.hi = std::max(q.hi, p.position_m);
    ++q.n;
  }
  sc.ngroups = ng;
}

// The table's group of (lane li, key h) in this call, or ngroups when it has none.
std::size_t FindGroup(const FusionScratch& sc, std::size_t li, uint64_t h) {
  const std::size_t cap = sc.slots.size();
  const uint64_t gen = uint64_t{sc.generation} << 32;
  std::size_t slot = static_cast<std::size_t>(h ^ (h >> 32) ^ li) & (cap - 1);
  while ((sc.slots[slot] & kSlotGeneration) == gen) {
    const std::size_t k = sc.slots[slot] & kSlotIndex;
    if (sc.groups[k].lane == li && sc.groups[k].id_hash == h) return k;
    slot = (slot + 1) & (cap - 1);
  }
  return sc.ngroups;
}

bool KeyLess(const FusionScratch::Key& a, const FusionScratch::Key& b) {
  return a.lane != b.lane ? a.lane < b.lane : a.id_hash < b.id_hash;
}

// Groups in (lane, key) order: the cell sums add in this order. No two groups share both
// (one key is one vehicle), so the order is total and any correct sort gives the same
// sequence. Most groups are the last call's vehicles (the window slides by one control
// interval): the last call's order, its keys looked up in this call's table, is already
// sorted; only the new groups are sorted, and the two sorted lists merged.
void SortGroups(FusionScratch& sc) {
  const std::vector<FusionScratch::Group>& groups = sc.groups;
  std::vector<FusionScratch::Key>& order = sc.order;
  const std::size_t n = sc.ngroups;
  std::vector<FusionScratch::Key>& kept = sc.kept;
  std::vector<FusionScratch::Key>& fresh = sc.fresh;
  kept.clear();
  fresh.clear();
  sc.placed.assign(n, 0);
  for (const FusionScratch::Key& k : order) {
    const std::size_t g = FindGroup(sc, k.lane, k.id_hash);
    if (g == n) continue;
    kept.push_back({k.lane, k.id_hash, g});
    sc.placed[g] = 1;
  }
  for (std::size_t k = 0; k < n; ++k)
    if (!sc.placed[k]) fresh.push_back({groups[k].lane, groups[k].id_hash, k});
  std::sort(fresh.begin(), fresh.end(), KeyLess);
  order.resize(n);
  std::merge(kept.begin(), kept.end(), fresh.begin(), fresh.end(), order.begin(), KeyLess);
}

// Lane li's cell sums (sc.sum / sc.count, and sc.ksum / sc.kcount with the density
// channel) from its groups, which start at sc.order[*g]; advances *g past them. Sets the
// lane's vehicle count and cell densities.
void SumLaneCells(const ControlOptions& opts, std::size_t li, std::size_t ncells, FusionScratch& sc,
                  std::size_t* g, FusedLane* lane) {
  const bool gaps = opts.density_channel;
  std::vector<double>& sum = sc.sum;
  std::vector<double>& count = sc.count;
  std::vector<double>& ksum = sc.ksum;
  std::vector<double>& kcount = sc.kcount;
  lane->vehicles = 0;
  lane->cells_overridden = 0;
  std::fill(sum.begin(), sum.end(), 0.0);
  std::fill(count.begin(), count.end(), 0.0);
  if (gaps) {
    std::fill(ksum.begin(), ksum.end(), 0.0);
    std::fill(kcount.begin(), kcount.end(), 0.0);
  }
  // First each group's mean and cells, in a loop of its own: the divisions and floors of
  // one group do not wait for the previous group's cell loops (which they bound).
  const std::size_t g0 = *g;
  std::size_t g1 = g0;
  while (g1 < sc.order.size() && sc.order[g1].lane == li) ++g1;
  std::vector<FusionScratch::Span>& spans = sc.spans;
  spans.resize(g1 - g0);
  for (std::size_t i = 0; i < spans.size(); ++i) {
    const FusionScratch::Group& q = sc.groups[sc.order[g0 + i].group];
    spans[i] = {q.s / static_cast<double>(q.n), q.kn > 0 ? q.ks / static_cast<double>(q.kn) : 0.0,
                CellOf(opts, ncells, q.lo), CellOf(opts, ncells, q.hi), q.kn > 0};
  }
  *g = g1;
  for (const FusionScratch::Span& sp : spans) {
    const double u = sp.u, kq = sp.kq;
    const std::size_t ka = sp.ka, kb = sp.kb;
    // One loop per pair of sums (each cell still adds the groups in order), so that they
    // vectorize.
    for (std::size_t k = ka; k <= kb; ++k) {
      sum[k] += u;
      count[k] += 1.0;
    }
    if (sp.gaps) {
      for (std::size_t k = ka; k <= kb; ++k) {
        ksum[k] += kq;
        kcount[k] += 1.0;
      }
    }
    ++lane->vehicles;
  }
  if (gaps) {
    lane->cell_density.resize(ncells);
    for (std::size_t k = 0; k < ncells; ++k)
      lane->cell_density[k] =
          kcount[k] > 0.0 ? ksum[k] / kcount[k] : std::numeric_limits<double>::quiet_NaN();
  } else {
    lane->cell_density.clear();
  }
}

// The segment of x: edges[s] <= x < edges[s + 1] (the last segment holds end_m).
std::size_t SegmentOf(const std::vector<double>& edges, double x) {
  return static_cast<std::size_t>(std::upper_bound(edges.begin() + 1, edges.end() - 1, x) -
                                  (edges.begin() + 1));
}

// The count channel (header): segment edges (midpoints between the segment knots), the
// pings per (lane, segment), and the number of distinct ping instants M, which it returns
// (0: no count channel).
double CountPings(const ControlOptions& opts, const design::SpeedProfile& segment, std::size_t nl,
                  FusionScratch& sc) {
  const std::vector<double>& sx = segment.x();
  const std::size_t nseg = sx.size();
  if (!(opts.density_channel && opts.count_penetration > 0.0) || nseg == 0) return 0.0;
  std::vector<double>& edges = sc.seg_edges;
  edges.resize(nseg + 1);
  edges.front() = opts.start_m;
  edges.back() = opts.end_m;
  for (std::size_t i = 1; i < nseg; ++i) edges[i] = 0.5 * (sx[i - 1] + sx[i]);
  sc.seg_count.assign(nl * nseg, 0.0);
  for (std::size_t i = 0; i < sc.count_x.size(); ++i)
    sc.seg_count[sc.count_lane[i] * nseg + SegmentOf(edges, sc.count_x[i])] += 1.0;
  std::sort(sc.count_t.begin(), sc.count_t.end());
  return static_cast<double>(std::unique(sc.count_t.begin(), sc.count_t.end()) -
                             sc.count_t.begin());
}

// Lane li's cells where no gap was read: the density its segment's pings imply, n / (M
// length penetration) (Edie's density of the AVs, over the penetration rate).
void FillCountDensity(const ControlOptions& opts, std::size_t li, std::size_t ncells,
                      double instants, const FusionScratch& sc, FusedLane* lane) {
  const double c = opts.fusion_cell_m;
  auto cell_lo = [&](std::size_t k) { return opts.start_m + c * static_cast<double>(k); };
  auto cell_hi = [&](std::size_t k) {
    return k + 1 == ncells ? opts.end_m : opts.start_m + c * static_cast<double>(k + 1);
  };
  const std::vector<double>& edges = sc.seg_edges;
  const std::size_t nseg = edges.size() - 1;
  for (std::size_t k = 0; k < ncells; ++k) {
    if (std::isfinite(lane->cell_density[k])) continue;  // a gap was read here
    const std::size_t sg = SegmentOf(edges, 0.5 * (cell_lo(k) + cell_hi(k)));
    const double n = sc.seg_count[li * nseg + sg], len = edges[sg + 1] - edges[sg];
    if (n > 0.0 && len > 0.0) lane->cell_density[k] = n / (instants * len * opts.count_penetration);
  }
}

// The lane's profile: the segment knots, with each run of observed cells replaced by the
// cells' mean speeds at their centres, bracketed by the segment's speeds at the run's ends
// (no observation: the segment estimate itself).
void SpliceLaneProfile(const ControlOptions& opts, const design::SpeedProfile& segment,
                       std::size_t ncells, const FusionScratch& sc, FusedLane* lane) {
  const double c = opts.fusion_cell_m;
  auto cell_lo = [&](std::size_t k) { return opts.start_m + c * static_cast<double>(k); };
  auto cell_hi = [&](std::size_t k) {
    return k + 1 == ncells ? opts.end_m : opts.start_m + c * static_cast<double>(k + 1);
  };
  const std::vector<double>& sum = sc.sum;
  const std::vector<double>& count = sc.count;
  const std::vector<double>& sx = segment.x();
  const std::vector<double>& sv = segment.v();
  if (lane->vehicles == 0) {
    lane->x.assign(sx.begin(), sx.end());
    lane->v.assign(sv.begin(), sv.end());
    return;
  }
  // Written in place (no push_back per knot): at most every segment knot, every cell centre
  // and two ends per run of covered cells.
  const std::size_t bound = sx.size() + 2 * ncells + 2;
  lane->x.resize(std::max(lane->x.size(), bound));
  lane->v.resize(std::max(lane->v.size(), bound));
  double* xo = lane->x.data();
  double* vo = lane->v.data();
  std::size_t nk = 0;
  auto put = [&](double x, double v) {
    xo[nk] = x;
    vo[nk] = v;
    ++nk;
  };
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
      put(sx[j], sv[j]);
      ++j;
    }
    put(a, segment(a));
    for (std::size_t q = k; q <= kb; ++q) {
      put(0.5 * (cell_lo(q) + cell_hi(q)), sum[q] / count[q]);
      ++lane->cells_overridden;
    }
    put(b, segment(b));
    while (j < sx.size() && sx[j] <= b) ++j;
    k = kb + 1;
  }
  for (; j < sx.size(); ++j) put(sx[j], sv[j]);
  lane->x.resize(nk);
  lane->v.resize(nk);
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
  const std::size_t ncells = FusionCells(opts);
  GroupPings(opts, pings, now, sc, &st);
  SortGroups(sc);
  sc.sum.resize(ncells);
  sc.count.resize(ncells);
  if (opts.density_channel) {
    sc.ksum.resize(ncells);
    sc.kcount.resize(ncells);
  }
  const double instants = CountPings(opts, segment, nl, sc);
  std::size_t g = 0;
  for (std::size_t li = 0; li < nl; ++li) {
    FusedLane& lane = (*lanes)[li];
    SumLaneCells(opts, li, ncells, sc, &g, &lane);
    st.vehicles += lane.vehicles;
    if (opts.density_channel && instants > 0.0)
      FillCountDensity(opts, li, ncells, instants, sc, &lane);
    SpliceLaneProfile(opts, segment, ncells, sc, &lane);
  }
  return st;
}

}  // namespace vsl::control
