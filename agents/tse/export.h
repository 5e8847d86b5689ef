// Export of the TSE frontier predictor (`vsl tse export`). No LibTorch in this header.
//
// One self-contained TorchScript archive that torch::jit::load (C++) and torch.jit.load
// (Python) open:
//
//   forward(speed: Tensor[B, H, S] float32, time_of_day_s: Tensor[B] float) -> Tensor[B, S]
//       P(segment j is the congested side of a congestion frontier horizon_s after the
//       newest snapshot), in [0, 1]. speed are INRIX-like segment speeds in m/s at the
//       segment centres segment_position_m, the H snapshots step_s apart, oldest first;
//       time_of_day_s is the newest snapshot's time, seconds after local midnight. The
//       input normalization is inside the module; the layers repeat agents/tse/model.h
//       operation by operation (the exported module reproduces the trained network to
//       float rounding).
//
// Contract attributes (what a user must match before calling forward; src/planner/
// frontier_predictor.h checks them on load):
//   format_version       int    kTsePredictorFormatVersion (1)
//   segment_position_m   Tensor float64 [S], segment centres (m), strictly increasing: the
//                        road the model was trained on (positions, not offsets: INRIX
//                        segments are fixed places on the road)
//   history_steps        int    H, the input window (the paper: 6 one-minute snapshots)
//   step_s               float  spacing of the snapshots (s)
//   horizon_s            float  the latency it undoes: the labels are horizon_s after the
//                        newest input (the paper: 180 s, INRIX's latency)
//   threshold            float  probability above which a segment is a predicted frontier
//   congested_speed_mps, min_speed_drop_mps  float  the PeMS thresholds of its labels
//                        (speed filling finds the current frontiers with the same ones)
//   fill_max_match_distance_m, fill_new_frontier_speed_mps  float, fill_vanish  str
//                        ("hold" | "dissolve"): the speed-filling options it was validated
//                        with (src/tse/speed_filling.h)
//   d_model, heads, layers  int  the architecture, for the record
//   config               str    the training config (TOML)
//   created_by           str
// The file is written atomically.
#ifndef VSL_AGENTS_TSE_EXPORT_H_
#define VSL_AGENTS_TSE_EXPORT_H_

#include <cstdint>
#include <string>

namespace vsl::agents {

constexpr int64_t kTsePredictorFormatVersion = 1;

// Reads a TSE checkpoint (checkpoint.h) and writes the TorchScript predictor.
// vsl::InputError for a bad checkpoint.
void ExportTsePredictor(const std::string& checkpoint_path, const std::string& out_path,
                        const std::string& created_by);

}  // namespace vsl::agents

#endif  // VSL_AGENTS_TSE_EXPORT_H_
