// Frontier vectors, their positions, and the constant-velocity baseline of the prediction
// module (paper, "TSE Enhancement": "Congestion Frontier Types", "Frontier Tracking").
//
// A frontier vector has one flag per INRIX segment: flags[j] = 1 when segment j is the
// congested (upstream) side of a PeMS frontier (dataset.h FrontierVector), so the frontier
// itself lies on the boundary between segments j and j + 1. Segment edges of centres
// x_0 < ... < x_{S-1}: e_0 = x_0 - (x_1 - x_0) / 2, e_j = (x_{j-1} + x_j) / 2,
// e_S = x_{S-1} + (x_{S-1} - x_{S-2}) / 2; frontier j lies at e_{j+1} (for equal segments,
// the midpoint FindFrontiers reports).
//
// Constant-velocity extrapolation (the baseline the Transformer must beat besides
// persistence): the frontiers of every snapshot of the input window are linked into tracks
// and each newest frontier is moved by its least-squares speed times the horizon. Linking
// and the LS speed are design::ClassifyFrontiers' (nearest frontier of the previous update
// within max_match_distance_m, one-to-one, greedy from the newest update backwards), with
// persistence_updates = the window length, so a track uses every snapshot it was seen in.
#ifndef VSL_SRC_TSE_FRONTIER_TRACKING_H_
#define VSL_SRC_TSE_FRONTIER_TRACKING_H_

#include <cstddef>
#include <cstdint>
#include <vector>

#include "src/design/bottleneck_identification.h"

namespace vsl::tse {

// Segment edges e_0..e_S of centres x (n >= 2, strictly increasing).
std::vector<double> SegmentEdges(const double* x, std::size_t n);
// Positions e_{j+1} of the flagged segments, upstream to downstream.
std::vector<double> FrontierPositions(const uint8_t* flags, const double* x, std::size_t n);
// Flags of frontier positions: each position sets the segment j whose downstream edge
// e_{j+1} is nearest (j in [0, n - 2]); positions more than half a segment outside
// (e_1, e_{n-1}) are dropped (the frontier left the covered road).
std::vector<uint8_t> FlagsFromPositions(const std::vector<double>& positions, const double* x,
                                        std::size_t n);

// Constant-velocity extrapolation. window: h snapshots of n speeds (oldest first, row-major),
// step_s apart; returns the extrapolated positions of the newest snapshot's frontiers
// (unsorted order of the newest frontiers). opts: the PeMS thresholds and link distance.
std::vector<double> ExtrapolateFrontiers(const design::FrontierOptions& opts, const double* window,
                                         std::size_t h, const double* x, std::size_t n,
                                         double step_s, double horizon_s);

}  // namespace vsl::tse

#endif  // VSL_SRC_TSE_FRONTIER_TRACKING_H_
