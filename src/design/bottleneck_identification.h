// Congestion-frontier identification and standing-bottleneck / shockwave tracking
// (paper, section "TSE Enhancement": frontiers labelled "based on the PeMS bottleneck
// identification procedure" of Chen et al. 2004, "Congestion Frontier Types";
// Chen, Skabardonis, Varaiya, "Systematic identification of freeway bottlenecks", 2004).
//
// Direction: traffic flows to +x. A standing bottleneck holds congested (slow) traffic
// UPSTREAM of its head and free flow DOWNSTREAM. A congestion frontier is therefore a
// pair of adjacent profile knots (x_j, x_{j+1}) with
//     v_j < congested_speed_mps                  (upstream side congested), and
//     v_{j+1} - v_j >= min_speed_drop_mps        (going downstream, speed jumps up).
// Consecutive frontier pairs (j-1, j), (j, j+1) sharing a knot (a staircase recovery)
// are merged into one frontier: the most downstream pair (the head of the queue).
// The frontier position is the midpoint (x_j + x_{j+1}) / 2: for INRIX-like segment
// centres that is the boundary between the last congested and the first free segment.
// Run this on the raw (unsmoothed) TSE: smoothing spreads the jump over the window.
//
// Over successive updates, frontiers are linked into tracks (nearest frontier of the
// previous update within max_match_distance_m, one-to-one, greedy from the newest
// update backwards). A track present in each of the last K = persistence_updates
// updates is
//   kStanding   if its positions over those K updates span <= standing_tolerance_m
//               (range max - min); its location x_bn is the mean of the K positions;
//   kShockwave  if not standing and the least-squares line x(t) = x0 + c t through the K
//               points has c <= -min_shock_speed_mps (moves upstream), every step moves
//               upstream or stays (x_{k+1} - x_k <= standing_tolerance_m), and the RMS
//               residual is <= shock_residual_tolerance_m (steady speed); speed_mps = c
//               (negative: upstream);
//   kTransient  otherwise (also every track younger than K updates).
#ifndef VSL_SRC_DESIGN_BOTTLENECK_IDENTIFICATION_H_
#define VSL_SRC_DESIGN_BOTTLENECK_IDENTIFICATION_H_

#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "src/design/profile.h"

namespace vsl::design {

struct FrontierOptions {
  // PeMS defaults (Chen et al. 2004): congested below 40 mph, speed differential 20 mph.
  double congested_speed_mps = 17.88;         // > 0
  double min_speed_drop_mps = 8.94;           // > 0
  int persistence_updates = 3;                // K >= 2
  double standing_tolerance_m = 200.0;        // >= 0
  double max_match_distance_m = 1500.0;       // > 0, link distance between updates
  double min_shock_speed_mps = 1.0;           // > 0
  double shock_residual_tolerance_m = 200.0;  // >= 0
  // Throws vsl::InputError naming `prefix`.<field> and the value.
  void Validate(const std::string& prefix = "bottleneck") const;
};

// One frontier in one profile.
struct Frontier {
  double position_m = 0.0;            // (x_j + x_{j+1}) / 2
  double upstream_speed_mps = 0.0;    // v_j (congested side)
  double downstream_speed_mps = 0.0;  // v_{j+1} (free side)
  std::size_t upstream_index = 0;     // j
};

// All frontiers of one profile, upstream to downstream. Validates nothing beyond what
// SpeedProfile guarantees; opts must be valid.
std::vector<Frontier> FindFrontiers(const FrontierOptions& opts, const SpeedProfile& v);
// Raw-array form (x strictly increasing), appends to *out after clearing it.
void FindFrontiers(const FrontierOptions& opts, const double* x, const double* v, std::size_t n,
                   std::vector<Frontier>* out);

enum class FrontierType { kTransient, kStanding, kShockwave };
const char* FrontierTypeName(FrontierType t);  // "transient", "standing", "shockwave"

// A frontier of the newest update together with its classification.
struct TrackedFrontier {
  FrontierType type = FrontierType::kTransient;
  double position_m = 0.0;       // position in the newest update
  double mean_position_m = 0.0;  // mean over the last min(age, K) updates
  double speed_mps = 0.0;        // LS speed over the last min(age, K) updates (0 if age 1)
  int age_updates = 1;           // consecutive updates the track has been seen (capped K)
};

struct BottleneckReport {
  std::vector<TrackedFrontier> frontiers;  // of the newest update, upstream to downstream
  // Location x_bn of the most downstream standing bottleneck (its mean_position_m), the
  // one the buffer design uses; nullopt when there is none.
  std::optional<double> standing_bottleneck_m;
};

// One update of the history: the frontiers of the profile at time_s.
struct FrontierSnapshot {
  double time_s = 0.0;
  std::vector<Frontier> frontiers;
};
// One update given as a profile.
struct TimedProfile {
  double time_s = 0.0;
  SpeedProfile speed;
};

// Stateless classification of a history (oldest first, strictly increasing time_s;
// otherwise vsl::InputError). Only the last K entries matter. Empty history -> empty
// report.
BottleneckReport ClassifyFrontiers(const FrontierOptions& opts,
                                   const std::vector<FrontierSnapshot>& history);
// Working storage of ClassifyFrontiers, kept by a caller that classifies every update (the
// tracker) so that an update allocates nothing. Copies start empty: it is scratch.
struct ClassifyScratch {
  struct Pair {
    double d;
    std::size_t track, frontier;
  };
  std::vector<std::pair<double, double>> points;
  std::vector<std::size_t> len;
  std::vector<char> alive, matched_track, used;
  std::vector<Pair> pairs;
  ClassifyScratch() = default;
  ClassifyScratch(const ClassifyScratch&) {}
  ClassifyScratch& operator=(const ClassifyScratch&) { return *this; }
  ClassifyScratch(ClassifyScratch&&) = default;
  ClassifyScratch& operator=(ClassifyScratch&&) = default;
};
// The same into *report (its storage reused), with *scratch's.
void ClassifyFrontiers(const FrontierOptions& opts, const std::vector<FrontierSnapshot>& history,
                       BottleneckReport* report, ClassifyScratch* scratch);
BottleneckReport IdentifyBottlenecks(const FrontierOptions& opts,
                                     const std::vector<TimedProfile>& history);

// Stateful tracker: one profile per update, keeps the frontiers of the last K updates
// (not the profiles). Update() returns the same report as IdentifyBottlenecks() on the
// full history of profiles given so far.
class BottleneckTracker {
 public:
  // Validates opts (vsl::InputError).
  explicit BottleneckTracker(const FrontierOptions& opts);
  // time_s must increase strictly between updates (vsl::InputError otherwise).
  const BottleneckReport& Update(double time_s, const SpeedProfile& speed);
  const BottleneckReport& Update(double time_s, const double* x, const double* v, std::size_t n);
  const BottleneckReport& report() const { return report_; }
  std::size_t updates() const { return updates_; }
  void Reset();
  // The kept history (last K updates, oldest first), and a tracker put back into the state
  // that history describes (its report recomputed): the RL env saves and restores it.
  const std::vector<FrontierSnapshot>& history() const { return history_; }
  void Restore(std::vector<FrontierSnapshot> history, std::size_t updates);

 private:
  FrontierOptions opts_;
  std::vector<FrontierSnapshot> history_;  // last K, oldest first
  BottleneckReport report_;
  std::size_t updates_ = 0;
  ClassifyScratch scratch_;
};

}  // namespace vsl::design

#endif  // VSL_SRC_DESIGN_BOTTLENECK_IDENTIFICATION_H_
