// The TSE prediction dataset (paper, section "TSE Enhancement", "Prediction Module":
// "Training Data", "Data Input", "Network Output"): windows of INRIX-like segment speeds
// and the congestion-frontier vector `horizon_s` after the newest snapshot of the window.
//
// One sample = the last `history_steps` snapshots of segment speeds, `step_s` apart (the
// paper: 6 minutes of 1-minute INRIX data), the time of day of the newest one, and as labels
// the PeMS frontier vector (src/design/bottleneck_identification.h FindFrontiers) and the
// segment speeds at newest + horizon_s (the paper: 3 minutes, INRIX's latency).
//
// HDF5 layout (format "vsl-tse-dataset", format_version 1). S segments, H = history_steps,
// N samples. Any file in this layout loads, whatever wrote it (real INRIX exports can
// replace the simulated mornings); numeric datasets may be stored in any HDF5 numeric type,
// they are converted on reading.
//
//   dataset               shape      type     unit  meaning
//   /segment_position_m   (S,)       float64  m     segment centres, strictly increasing
//   /speed_mps            (N, H, S)  float32  m/s   input windows, oldest snapshot first;
//                                                   [n, H-1, :] is the newest
//   /time_of_day_s        (N,)       float64  s     time of day of the newest snapshot,
//                                                   seconds after local midnight, [0, 86400)
//   /frontier             (N, S)     uint8    -     labels: 1 where segment j is the
//                                                   congested (upstream) side of a frontier,
//                                                   i.e. FindFrontiers' upstream_index == j,
//                                                   in the profile at newest + horizon_s
//   /target_speed_mps     (N, S)     float32  m/s   segment speeds at newest + horizon_s (the
//                                                   truth of the speed-filling MAE)
//   /day                  (N,)       int32    -     day (morning) id: splits never cut a day
//
//   root attribute        type    meaning
//   format                str     "vsl-tse-dataset"
//   format_version        int64   1
//   step_s                float64 snapshot spacing (s), > 0
//   history_steps         int64   H >= 1
//   horizon_s             float64 label time after the newest input (s), > 0
//   congested_speed_mps   float64 PeMS threshold the labels were made with (> 0)
//   min_speed_drop_mps    float64 PeMS speed differential of the labels (> 0)
//   source                str     free text ("simulated: vsl tse dataset", "inrix ...")
//   config                str     the generating config (TOML), may be empty
//   units                 str     a one-line summary of the table above
// Every check of ReadTseDataset names the file and the dataset or attribute (vsl::
// InputError, exit 2): missing, wrong rank or shape, non-finite or negative speeds, labels
// other than 0/1, times of day outside [0, 86400), positions not strictly increasing.
#ifndef VSL_SRC_TSE_DATASET_H_
#define VSL_SRC_TSE_DATASET_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "src/design/bottleneck_identification.h"

namespace vsl::tse {

inline constexpr int64_t kDatasetFormatVersion = 1;
inline constexpr char kDatasetFormat[] = "vsl-tse-dataset";
inline constexpr double kSecondsPerDay = 86400.0;

struct TseDataset {
  std::vector<double> segment_position_m;  // S
  int64_t history_steps = 0;               // H
  double step_s = 60.0;
  double horizon_s = 180.0;
  double congested_speed_mps = 0.0;
  double min_speed_drop_mps = 0.0;
  std::string source;
  std::string config;
  std::vector<float> speed_mps;         // N * H * S
  std::vector<double> time_of_day_s;    // N
  std::vector<uint8_t> frontier;        // N * S
  std::vector<float> target_speed_mps;  // N * S
  std::vector<int32_t> day;             // N

  std::size_t segments() const { return segment_position_m.size(); }
  std::size_t samples() const { return time_of_day_s.size(); }
  // Window n, snapshot h (0 = oldest), segment j.
  float speed(std::size_t n, std::size_t h, std::size_t j) const {
    return speed_mps[(n * static_cast<std::size_t>(history_steps) + h) * segments() + j];
  }
  const float* window(std::size_t n) const {
    return speed_mps.data() + n * static_cast<std::size_t>(history_steps) * segments();
  }
  // The PeMS options the labels were made with (other FrontierOptions at their defaults).
  design::FrontierOptions frontier_options() const;
  // Throws vsl::InputError "<what>: <field> ..." on any inconsistency (sizes, values).
  void Validate(const std::string& what) const;
  // Appends the samples of other (same S, H, step, horizon, positions; else InputError).
  void Append(const TseDataset& other);
  // Keeps the samples whose day satisfies keep(day).
  template <typename Pred>
  TseDataset Filter(Pred keep) const;
};

// Frontier vector of one profile: flags[j] = 1 iff FindFrontiers reports upstream_index j.
std::vector<uint8_t> FrontierVector(const design::FrontierOptions& opts, const double* x,
                                    const double* v, std::size_t n);

// One day of snapshots, step_s apart, starting at time_of_day0_s: speeds[k * S + j].
struct DaySeries {
  int32_t day = 0;
  double time_of_day0_s = 0.0;
  std::vector<double> speed_mps;  // frames * S
  std::size_t frames(std::size_t segments) const { return speed_mps.size() / segments; }
};

// Windows every snapshot k with k >= H - 1 and k + horizon_steps < frames into samples of
// *out (whose positions, H, step, horizon and PeMS thresholds must already be set):
// inputs k-H+1..k, labels from snapshot k + horizon_s / step_s (an integer ratio, else
// InputError).
void AppendDaySamples(const DaySeries& day, TseDataset* out);

// HDF5 I/O of the layout above. Write is atomic (temporary + rename); std::runtime_error on
// I/O failure. Read throws vsl::InputError naming the file and the field.
void WriteTseDataset(const std::string& path, const TseDataset& d);
TseDataset ReadTseDataset(const std::string& path);

template <typename Pred>
TseDataset TseDataset::Filter(Pred keep) const {
  TseDataset out = *this;
  out.speed_mps.clear();
  out.time_of_day_s.clear();
  out.frontier.clear();
  out.target_speed_mps.clear();
  out.day.clear();
  const std::size_t s = segments(), hs = static_cast<std::size_t>(history_steps) * s;
  for (std::size_t n = 0; n < samples(); ++n) {
    if (!keep(day[n])) continue;
    out.speed_mps.insert(out.speed_mps.end(), speed_mps.begin() + n * hs,
                         speed_mps.begin() + (n + 1) * hs);
    out.time_of_day_s.push_back(time_of_day_s[n]);
    out.frontier.insert(out.frontier.end(), frontier.begin() + n * s, frontier.begin() + (n + 1) * s);
    out.target_speed_mps.insert(out.target_speed_mps.end(), target_speed_mps.begin() + n * s,
                                target_speed_mps.begin() + (n + 1) * s);
    out.day.push_back(day[n]);
  }
  return out;
}

}  // namespace vsl::tse

#endif  // VSL_SRC_TSE_DATASET_H_
