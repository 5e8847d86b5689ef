// Observation memory of the buffer policy (issue 27, item 2): the policy sees the last K
// site observations and its last A actions, stacked into one row, instead of one snapshot.
// One snapshot cannot tell a rising queue from a draining one of the same shape; K
// snapshots a control interval apart carry the trend, and the last actions carry what the
// buffer is already doing about it.
//
// Stacked rows rather than a recurrent cell (GRU): the exported network stays a plain
// forward(obs[B, obs_dim]) with no hidden state crossing the TorchScript boundary, the
// memory is a few floats that the env saves with its state and the planner persists as
// text, and the row the env trains on is the row the planner builds, value for value
// (parity, tests/envs/parity_test.cc). A GRU would need its state in the archive's
// contract, in the env's saved state and in the trainer's rollouts (truncated BPTT).
//
// Layout of one row (n = number of observation points, MemoryLayout::Dim):
//   [obs_t (n), obs_{t-1} (n), ..., obs_{t-K+1} (n), a_{t-1}, a_{t-2}, ..., a_{t-A}]
// obs_t is the observation of this update; a_{t-1} the rho_b designed at the previous update
// (veh/m, after control::RhoBOfAction: 0 for "off"). Before K updates exist, the missing
// snapshots repeat the oldest one seen (the first observation fills every slot); actions not
// taken yet read 0. K = 1, A = 0 is the memoryless row: the observation itself, bit for bit.
#ifndef VSL_SRC_CONTROL_OBSERVATION_MEMORY_H_
#define VSL_SRC_CONTROL_OBSERVATION_MEMORY_H_

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "src/control/buffer_policy.h"

namespace vsl::control {

// MemoryLayout (the row layout above) is declared in buffer_policy.h.

// The ring of one observation row's history (layout above).
class ObservationMemory {
 public:
  ObservationMemory() = default;
  ObservationMemory(MemoryLayout layout, std::size_t n);
  // Forgets everything: the next PushSnapshot fills every snapshot slot, actions read 0.
  void Reset();
  bool empty() const { return !seen_; }
  // The observation of this update (n values).
  void PushSnapshot(const float* obs);
  void PushSnapshot(const double* obs);
  // The rho_b designed with this update's row (becomes a_{t-1} of the next row).
  void PushAction(double rho_b);
  // The stacked row (layout.Dim(n) floats), newest first.
  void Write(float* row) const;

  const MemoryLayout& layout() const { return layout_; }
  std::size_t points() const { return n_; }
  // Flat state, for the env's SaveState and the planner's state file: snapshots (K n,
  // newest first), actions (A, newest first), seen.
  const std::vector<float>& snapshots() const { return snaps_; }
  const std::vector<float>& actions() const { return acts_; }
  // Throws std::invalid_argument when the sizes do not fit the layout.
  void Restore(const std::vector<float>& snapshots, const std::vector<float>& actions, bool seen);

 private:
  template <class T>
  void Push(const T* obs);
  MemoryLayout layout_;
  std::size_t n_ = 0;
  std::vector<float> snaps_;  // K rows of n, newest first
  std::vector<float> acts_;   // A, newest first
  bool seen_ = false;
};

// A policy with memory in the planner (vsl plan, vsl microsim): the pipeline hands it the
// current observation rows (n values each, Plan order); it stacks them with the memory,
// queries the inner policy (which takes layout.Dim(n) values per row) and pushes the rho_b
// it returns. The memory follows each lane's primary site (its most downstream one, the
// site whose observation the env trains on, pipeline.h), one ring per lane, as the env's
// one ring follows its primary site: the ring holds the primary rows' observations and the
// lane's rho_b; the primary row is the ring's row (value for value the env's, parity), any
// other site's row is its own observation followed by the ring's older entries. Rows are
// assigned to lanes by BeginUpdate's row_lane (without it, each row is its own lane); when
// the number of lanes with rows changes, every ring starts again. BeginUpdate
// reinitialises the memory when the previous update is more than max_age_s older than now
// (the planner's staleness, planner.max_snapshot_age_s): a memory across a gap describes
// traffic that is gone. (Without a known head an update may have no site and no query:
// the env's ring then still takes the anchor's observation, the planner's does not.)
class MemoryPolicy : public BufferPolicy {
 public:
  explicit MemoryPolicy(std::shared_ptr<BufferPolicy> inner);
  const std::vector<double>& obs_positions_m() const override { return inner_->obs_positions_m(); }
  double rho_b_min() const override { return inner_->rho_b_min(); }
  double rho_b_max() const override { return inner_->rho_b_max(); }
  std::optional<double> rho_b_off_above() const override { return inner_->rho_b_off_above(); }
  // The rows this policy takes are the plain observations.
  MemoryLayout memory() const override { return {}; }
  bool observes_density() const override { return inner_->observes_density(); }
  bool observes_zone() const override { return inner_->observes_zone(); }
  void Query(const float* obs, std::size_t batch, double* rho_b) override;
  std::string Describe() const override;
  std::string BeginUpdate(double now, double max_age_s,
                          const std::vector<std::size_t>& row_lane) override;
  void ResetMemory() override;

  const MemoryLayout& layout() const { return layout_; }
  // One ring per lane with rows (in lane order).
  const std::vector<ObservationMemory>& rows() const { return rows_; }
  std::optional<double> last_time_s() const { return last_time_; }
  // Text state (the service's --memory-state file): layout, time of the last update, rows.
  std::string SaveState() const;
  // Throws vsl::InputError naming `name` when the text is not a state of this layout.
  void LoadState(const std::string& text, const std::string& name);

 private:
  std::shared_ptr<BufferPolicy> inner_;
  MemoryLayout layout_;
  std::vector<ObservationMemory> rows_;  // rings, one per lane with rows
  std::optional<double> last_time_, pending_time_;
  std::vector<std::size_t> row_lane_;  // of the next query (BeginUpdate), else empty
  std::vector<float> stacked_;
};

// p itself when its layout is memoryless (or p is null), else a fresh MemoryPolicy around it.
std::shared_ptr<BufferPolicy> WithMemory(std::shared_ptr<BufferPolicy> p);

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_OBSERVATION_MEMORY_H_
