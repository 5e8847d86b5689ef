// Fusion module of the TSE enhancement (paper, section "TSE Enhancement", "Fusion
// Module"): the INRIX segments are split into sub-segments (cells of
// planner.fusion_cell_m) and, per lane, every controlled vehicle's mean speed over the
// last update interval overwrites the sub-segments it drove through; lanes (and cells)
// without observations keep the segment estimate.
//
// Precisely, for the pings with time in [now - fusion_window_s, now], a known lane label
// and a position inside [start_m, end_m]:
//   - pings are grouped by (lane, vehicle_id) (a vehicle that changed lanes contributes
//     to each lane it drove in);
//   - a group's mean speed u is the arithmetic mean of its ping speeds (the paper's "30
//     ping records ... compute each vehicle's average speed over the past update
//     interval"), and it covers the cells from the one holding its most upstream ping to
//     the one holding its most downstream ping (the sub-segments it drove through);
//   - a cell covered by several groups takes the mean of their u.
// The fused lane profile (piecewise linear knots, like the segment profile) is the segment
// profile outside every maximal run [a, b] of covered cells and, inside a run, the knots
// (a, v_seg(a)), (centre of each covered cell, its u), (b, v_seg(b)): outside the runs it
// coincides with the segment estimate exactly, at covered cell centres it equals the
// observations, and the change happens within half a cell of each run end.
//
// The density channel (issue 27, planner.density_channel): a ping with a space gap g to
// its leader implies the local density k = lanes_per_profile / (g + vehicle_length_m)
// (one lane's spacing is g plus the leader's length; the profile aggregates
// lanes_per_profile lanes). A group's k is the mean over its pings with a gap, and covers
// the same cells as its speed; a cell covered by several such groups takes their mean.
// FusedLane::cell_density holds it per fusion cell (NaN where no AV with a gap drove),
// only with density_channel on; the pipeline takes the FD of the fused speed elsewhere.
//
// The count channel (issue 27 item 1, planner.count_penetration = p > 0): where no gap was
// read, a segment the AVs pinged in takes the density their count implies, Edie's (1963)
// generalised density of the AVs over 1 / p: k = n / (M L p), n the pings of the lane in
// the segment over the window, M the distinct ping instants in the window (each AV pings
// once per instant, so n / M is the mean number of AVs there), L the segment's length (the
// segment profile's knots are segment centres; a segment ends half-way to the next knot,
// the first and last at the corridor ends). A segment without AV pings keeps the FD. That
// fallback conditions the count on n >= 1, so at a low expected count lambda = k L p it
// reads high by 1 / (1 - exp(-lambda)) (docs/results.md measures what the learner makes
// of it).
#ifndef VSL_SRC_CONTROL_FUSION_H_
#define VSL_SRC_CONTROL_FUSION_H_

#include <cstddef>
#include <cstdint>
#include <vector>

#include "src/control/tse.h"
#include "src/design/profile.h"

namespace vsl::control {

struct ControlOptions;

struct FusionStats {
  std::size_t pings_used = 0;              // in window, corridor and a known lane
  std::size_t pings_outside_window = 0;    // time not in [now - window, now]
  std::size_t pings_outside_corridor = 0;  // position not in [start_m, end_m]
  std::size_t pings_unknown_lane = 0;      // lane not in planner.lane_nums
  std::size_t vehicles = 0;                // (lane, vehicle) groups used
};

struct FusedLane {
  std::vector<double> x, v;          // knots of the fused profile
  std::vector<double> cell_density;  // veh/m per fusion cell, NaN: no gap (density channel)
  std::size_t vehicles = 0;          // groups in this lane
  std::size_t cells_overridden = 0;  // covered cells in this lane
};

// Working storage of FuseLanes, kept between calls by a caller that fuses often (the
// pipeline) so that an update allocates nothing.
struct FusionScratch {
  // One (lane, vehicle) group: its pings' speed sum (in ping order), count and extent.
  struct Group {
    std::size_t lane, n;
    uint64_t id_hash;
    double s, lo, hi;
    double ks = 0.0;     // sum of the densities its gaps imply
    std::size_t kn = 0;  // pings with a gap
  };
  // Sort key of a group, held inline so that the sort does not chase indices.
  struct Key {
    std::size_t lane;
    uint64_t id_hash;
    std::size_t group;
  };
  std::vector<Group> groups;  // the first ngroups are the last call's
  std::size_t ngroups = 0;
  // Open-addressing table: generation << 32 | group index; a slot of another generation
  // is empty.
  std::vector<uint64_t> slots;
  uint32_t generation = 0;
  std::vector<Key> order;        // groups sorted by (lane, key); the next call starts from it
  std::vector<Key> kept, fresh;  // SortGroups: the last order's groups found again, the new
  std::vector<uint8_t> placed;   // SortGroups: a group is in kept
  // A lane's groups in order: mean speed, mean gap density, first and last cell, whether
  // it read a gap.
  struct Span {
    double u, kq;
    std::size_t ka, kb;
    bool gaps;
  };
  std::vector<Span> spans;
  std::vector<double> sum, count, ksum, kcount;
  // The count channel: the used pings' lane, position and time; segment edges and counts.
  std::vector<std::size_t> count_lane;
  std::vector<double> count_x, count_t, seg_edges, seg_count;
};

// The density a space gap implies (header): lanes_per_profile / (gap_m + vehicle_length_m).
double DensityOfGap(const ControlOptions& opts, double gap_m);
// The fusion cell holding x (the cells of FuseLanes: fusion_cell_m from start_m).
std::size_t FusionCellOf(const ControlOptions& opts, double x);

// Fuses the pings into one profile per lane (lanes in the order of opts.lane_nums).
// segment: the segment profile of the snapshot (knots inside the corridor). Reuses the
// storage of *lanes (resized to the lane count). Groups are formed and summed in a fixed
// order (lane, then the vehicle's key: the 64-bit FNV-1a hash of its id, VehicleKey in
// tse.h, then ping order), so the result depends on the pings' content and order only.
FusionStats FuseLanes(const ControlOptions& opts, const design::SpeedProfile& segment,
                      const std::vector<Ping>& pings, double now, std::vector<FusedLane>* lanes,
                      FusionScratch* scratch = nullptr);

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_FUSION_H_
