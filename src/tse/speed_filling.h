// Speed filling of the prediction module (paper, "TSE Enhancement", "Frontier Tracking" and
// Figure "prediction" (c)): "The recognized congestion frontiers serve as anchor points for
// mapping speed values from the latest INRIX data. [...] each wave frontier is tracked
// across successive frames. The speed arrays are then adaptively mapped to these tracked
// slots, undergoing interpolation and compression to accommodate varying interval lengths."
//
// Inputs: segment centres x (S), the latest speeds v (S), and the predicted frontier vector
// (frontier_tracking.h; the Transformer's or a baseline's). Our reading of the figure:
//
//  1. Current frontiers: FindFrontiers on v. Frontier i (congested side j_i, at edge
//     e_{j_i+1}) owns a slot: its congested run, segments k_i..j_i with v < congested_speed_mps,
//     not reaching past the previous frontier (k_i > j_{i-1}); source extent [e_{k_i}, e_{j_i+1}].
//  2. Tracking: predicted frontiers are linked one-to-one to current ones, nearest first
//     within max_match_distance_m, keeping the order along the road (a link that would
//     cross an earlier one is dropped).
//  3. A linked frontier moves its slot by d = (predicted - current) position: the slot keeps
//     its length (the jam travels as a block) and lands on [e_{k_i} + d, e_{j_i+1} + d], clamped to
//     the road and to the previous slot. The stretches between slots (and the road ends,
//     which stay put) are stretched or compressed to fill what is left: a piecewise linear,
//     non-decreasing map of the road onto itself.
//  4. Each piece (slot or stretch) carries its own speed array: a target centre in a piece is
//     mapped back into the piece's source extent and linearly interpolated among the source
//     centres inside that extent only (constant at its ends; the nearest centre when the
//     extent holds none), so the jump at a frontier stays as sharp as in the data.
//  5. A current frontier without a link: with vanish = kHold (default) its slot is an anchor
//     that stays where it is (the prediction moves only what it tracks; a frontier the model
//     misses keeps the observed congestion rather than erasing it); with kDissolve its
//     slot's speeds are replaced, before warping, by the linear interpolation between the
//     speeds just outside the slot (the jam dissolves into its surroundings).
//  6. A predicted frontier without a link appears: if its congested side j is not congested
//     after warping, v[j] is set to the mean congested-side speed of the current frontiers
//     (or new_frontier_speed_mps without any), a one-segment slot.
#ifndef VSL_SRC_TSE_SPEED_FILLING_H_
#define VSL_SRC_TSE_SPEED_FILLING_H_

#include <cstddef>
#include <cstdint>
#include <string>

#include "src/design/bottleneck_identification.h"

namespace vsl::tse {

enum class VanishMode { kHold, kDissolve };

struct FillOptions {
  // A frontier links to a predicted one at most this far away. 2 km in 3 minutes is a front
  // moving at 11 m/s (40 km/h): faster than the stop-and-go waves of the field (15-20 km/h).
  double max_match_distance_m = 2000.0;
  // Congested-side speed of an appearing frontier when the profile has no frontier to copy
  // it from: half the PeMS congested threshold (40 mph), the middle of the congested range.
  double new_frontier_speed_mps = 8.94;
  VanishMode vanish = VanishMode::kHold;
  void Validate(const std::string& prefix = "tse.fill") const;  // vsl::InputError naming the key
};

struct FillReport {
  int current = 0;    // frontiers of the latest profile
  int predicted = 0;  // predicted frontiers
  int linked = 0;     // current frontiers that moved to a predicted one
  int vanished = 0;   // current frontiers without a link
  int appeared = 0;   // predicted frontiers without a link
};

// Writes the predicted profile at the centres x into out (n values; out may not alias v).
// fo: the PeMS thresholds of the frontiers (congested_speed_mps, min_speed_drop_mps).
void FillPredictedSpeeds(const design::FrontierOptions& fo, const FillOptions& o, const double* x,
                         const double* v, const uint8_t* predicted_flags, std::size_t n,
                         double* out, FillReport* report = nullptr);

}  // namespace vsl::tse

#endif  // VSL_SRC_TSE_SPEED_FILLING_H_
