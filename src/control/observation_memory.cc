// Observation memory (observation_memory.h).
#include "src/control/observation_memory.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

#include "src/util/input_error.h"

namespace vsl::control {

void MemoryLayout::Validate(const std::string& prefix) const {
  // 64 intervals of an hour-long episode is already longer than its surge.
  if (snapshots < 1 || snapshots > 64)
    throw KeyError(prefix + ".memory_snapshots",
                   "value " + std::to_string(snapshots) + " must lie in [1, 64]");
  if (actions < 0 || actions > 64)
    throw KeyError(prefix + ".memory_actions",
                   "value " + std::to_string(actions) + " must lie in [0, 64]");
}

std::string MemoryLayout::Describe(std::size_t n) const {
  std::ostringstream os;
  os << "stacked " << snapshots << " x " << n << " obs + " << actions << " actions";
  return os.str();
}

ObservationMemory::ObservationMemory(MemoryLayout layout, std::size_t n)
    : layout_(layout),
      n_(n),
      snaps_(static_cast<std::size_t>(layout.snapshots) * n, 0.0f),
      acts_(static_cast<std::size_t>(layout.actions), 0.0f) {}

void ObservationMemory::Reset() {
  std::fill(snaps_.begin(), snaps_.end(), 0.0f);
  std::fill(acts_.begin(), acts_.end(), 0.0f);
  seen_ = false;
}

template <class T>
void ObservationMemory::Push(const T* obs) {
  if (!seen_) {
    for (int k = 0; k < layout_.snapshots; ++k)
      for (std::size_t j = 0; j < n_; ++j) snaps_[k * n_ + j] = static_cast<float>(obs[j]);
    seen_ = true;
    return;
  }
  // Shift one row towards the old end, newest into row 0.
  std::copy_backward(snaps_.begin(), snaps_.end() - static_cast<std::ptrdiff_t>(n_), snaps_.end());
  for (std::size_t j = 0; j < n_; ++j) snaps_[j] = static_cast<float>(obs[j]);
}

void ObservationMemory::PushSnapshot(const float* obs) { Push(obs); }
void ObservationMemory::PushSnapshot(const double* obs) { Push(obs); }

void ObservationMemory::PushAction(double rho_b) {
  if (acts_.empty()) return;
  std::copy_backward(acts_.begin(), acts_.end() - 1, acts_.end());
  acts_[0] = static_cast<float>(rho_b);
}

void ObservationMemory::Write(float* row) const {
  std::copy(snaps_.begin(), snaps_.end(), row);
  std::copy(acts_.begin(), acts_.end(), row + snaps_.size());
}

void ObservationMemory::Restore(const std::vector<float>& snapshots,
                                const std::vector<float>& actions, bool seen) {
  if (snapshots.size() != snaps_.size() || actions.size() != acts_.size())
    throw std::invalid_argument("observation memory: state of another layout");
  snaps_ = snapshots;
  acts_ = actions;
  seen_ = seen;
}

// ---------------------------------------------------------------------------------------

MemoryPolicy::MemoryPolicy(std::shared_ptr<BufferPolicy> inner)
    : inner_(std::move(inner)), layout_(inner_ ? inner_->memory() : MemoryLayout{}) {
  if (!inner_) throw std::logic_error("MemoryPolicy: no policy");
}

std::string MemoryPolicy::BeginUpdate(double now, double max_age_s,
                                      const std::vector<std::size_t>& row_lane) {
  pending_time_ = now;
  row_lane_ = row_lane;
  if (!last_time_ || rows_.empty()) return {};
  const double gap = now - *last_time_;
  if (max_age_s > 0.0 && gap > max_age_s) {
    ResetMemory();
    pending_time_ = now;
    std::ostringstream os;
    os << "policy memory reinitialised: " << gap << " s since the last update (time_s "
       << *last_time_ << ") exceeds planner.max_snapshot_age_s = " << max_age_s;
    return os.str();
  }
  return {};
}

void MemoryPolicy::ResetMemory() {
  rows_.clear();
  last_time_.reset();
  pending_time_.reset();
  row_lane_.clear();
}

void MemoryPolicy::Query(const float* obs, std::size_t batch, double* rho_b) {
  const std::size_t n = row_width();
  const std::size_t dim = layout_.Dim(n);
  // Each row's ring: its lane's (the lanes numbered in row order), each row its own lane
  // without BeginUpdate's assignment.
  std::vector<std::size_t> ring(batch);
  std::vector<std::size_t> primary;  // per ring: its lane's last row
  for (std::size_t b = 0; b < batch; ++b) {
    const bool same = row_lane_.size() == batch && b > 0 && row_lane_[b] == row_lane_[b - 1];
    if (!same) primary.push_back(b);
    ring[b] = primary.size() - 1;
    primary.back() = b;
  }
  // A changed number of lanes with rows: the rings no longer name the same lanes.
  if (rows_.size() != primary.size()) rows_.assign(primary.size(), ObservationMemory(layout_, n));
  for (std::size_t r = 0; r < primary.size(); ++r) rows_[r].PushSnapshot(obs + primary[r] * n);
  stacked_.resize(batch * dim);
  for (std::size_t b = 0; b < batch; ++b) {
    float* row = stacked_.data() + b * dim;
    rows_[ring[b]].Write(row);
    std::copy(obs + b * n, obs + (b + 1) * n, row);  // the row's own observation first
  }
  inner_->Query(stacked_.data(), batch, rho_b);
  for (std::size_t r = 0; r < primary.size(); ++r) rows_[r].PushAction(rho_b[primary[r]]);
  if (pending_time_) last_time_ = pending_time_;
  row_lane_.clear();
}

std::string MemoryPolicy::Describe() const {
  return inner_->Describe() + ", memory " + layout_.Describe(row_width());
}

namespace {
constexpr char kStateHeader[] = "vsl_policy_memory 1";
}  // namespace

std::string MemoryPolicy::SaveState() const {
  std::ostringstream os;
  os.precision(9);  // float32 round trip
  os << kStateHeader << "\n";
  os << "snapshots " << layout_.snapshots << " actions " << layout_.actions << " points "
     << row_width() << "\n";
  os.precision(17);
  os << "last_time_s " << (last_time_ ? *last_time_ : std::nan("")) << "\n";
  os.precision(9);
  os << "rows " << rows_.size() << "\n";
  for (const ObservationMemory& r : rows_) {
    os << (r.empty() ? 0 : 1);
    for (float v : r.snapshots()) os << ' ' << v;
    for (float v : r.actions()) os << ' ' << v;
    os << "\n";
  }
  return os.str();
}

void MemoryPolicy::LoadState(const std::string& text, const std::string& name) {
  std::istringstream is(text);
  auto bad = [&](const std::string& why) {
    throw InputError(name + ": not a policy memory state of this policy (" + why + ")");
  };
  std::string line;
  if (!std::getline(is, line) || line != kStateHeader) bad("missing header");
  std::string w1, w2, w3, w4;
  int k = 0, a = 0;
  std::size_t n = 0, rows = 0;
  if (!(is >> w1 >> k >> w2 >> a >> w3 >> n) || w1 != "snapshots" || w2 != "actions" ||
      w3 != "points")
    bad("bad layout line");
  if (k != layout_.snapshots || a != layout_.actions || n != row_width())
    bad("layout " + MemoryLayout{k, a}.Describe(n) + ", the policy's " +
        layout_.Describe(row_width()));
  std::string tv;
  if (!(is >> w4 >> tv) || w4 != "last_time_s") bad("bad last_time_s line");
  const double t = std::strtod(tv.c_str(), nullptr);
  if (!(is >> w1 >> rows) || w1 != "rows" || rows > 4096) bad("bad rows line");
  std::vector<ObservationMemory> out(rows, ObservationMemory(layout_, n));
  std::vector<float> s(layout_.Dim(n) - static_cast<std::size_t>(a)),
      act(static_cast<std::size_t>(a));
  for (std::size_t r = 0; r < rows; ++r) {
    int seen = 0;
    if (!(is >> seen)) bad("row " + std::to_string(r) + " truncated");
    for (float& v : s)
      if (!(is >> v) || !std::isfinite(v)) bad("row " + std::to_string(r) + " truncated");
    for (float& v : act)
      if (!(is >> v) || !std::isfinite(v)) bad("row " + std::to_string(r) + " truncated");
    out[r].Restore(s, act, seen != 0);
  }
  rows_ = std::move(out);
  last_time_ = std::isfinite(t) ? std::optional<double>(t) : std::nullopt;
  pending_time_.reset();
}

std::shared_ptr<BufferPolicy> WithMemory(std::shared_ptr<BufferPolicy> p) {
  if (!p || !p->memory().on()) return p;
  return std::make_shared<MemoryPolicy>(std::move(p));
}

}  // namespace vsl::control
