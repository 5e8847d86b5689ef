#include "src/planner/speed_planner.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "src/design/kernel_smoothing.h"
#include "src/model/input_error.h"

namespace vsl::planner {

const char* PlannerKindName(PlannerKind k) { return k == PlannerKind::kMpc ? "mpc" : "rl"; }

PlannerKind ParsePlannerKind(const std::string& name, const std::string& what) {
  if (name == "rl") return PlannerKind::kRl;
  if (name == "mpc") return PlannerKind::kMpc;
  throw InputError(what + ": expected \"rl\" or \"mpc\", got \"" + name + "\"");
}

SpeedPlanner::SpeedPlanner(PlannerOptions opts, std::shared_ptr<BufferPolicy> policy)
    : SpeedPlanner(std::move(opts), PlannerKind::kRl, std::move(policy)) {}

SpeedPlanner::SpeedPlanner(PlannerOptions opts, PlannerKind kind,
                           std::shared_ptr<BufferPolicy> policy)
    : opts_(std::move(opts)), kind_(kind), policy_(std::move(policy)) {
  opts_.Validate();
  if (kind_ == PlannerKind::kRl) {
    if (!policy_) throw InputError("planner: no policy given");
    CheckPolicyCompatible(*policy_, opts_, policy_->Describe());
  } else {
    mpc_ = std::make_unique<MpcPlanner>(opts_.mpc);
  }
  grid_ = opts_.Grid();
  Reset();
}

void SpeedPlanner::Reset() {
  trackers_.clear();
  for (std::size_t i = 0; i < opts_.lane_nums.size(); ++i)
    trackers_.emplace_back(opts_.bottleneck);
  last_time_.reset();
  updates_ = 0;
}

void SpeedPlanner::LoadSnapshot(const TseSnapshot& s) {
  const std::string& src = s.source.empty() ? std::string("tse snapshot") : s.source;
  if (!std::isfinite(s.time_s)) throw InputError(src + ": time_s is not finite");
  if (last_time_ && !(s.time_s > *last_time_))
    throw InputError(src + ": snapshot time_s = " + FormatValue(s.time_s) +
                     " is not after the previous update (time_s = " + FormatValue(*last_time_) + ")");
  if (s.position_m.size() != s.speed_mps.size())
    throw InputError(src + ": " + std::to_string(s.position_m.size()) + " positions but " +
                     std::to_string(s.speed_mps.size()) + " speeds");
  seg_x_.clear();
  seg_v_.clear();
  for (std::size_t j = 0; j < s.position_m.size(); ++j) {
    const double x = s.position_m[j], v = s.speed_mps[j];
    if (!std::isfinite(x) || !std::isfinite(v) || v < 0.0 || v > opts_.max_speed_mps)
      throw InputError(src + ": segment " + std::to_string(j) + " (position " + FormatValue(x) +
                       ", speed " + FormatValue(v) + "): need finite values and speed in [0, " +
                       "planner.max_speed_mps = " + FormatValue(opts_.max_speed_mps) + "]");
    if (j > 0 && !(x > s.position_m[j - 1]))
      throw InputError(src + ": segment positions must increase strictly, got " +
                       FormatValue(s.position_m[j - 1]) + " then " + FormatValue(x));
    if (x < opts_.start_m || x > opts_.end_m) continue;
    seg_x_.push_back(x);
    seg_v_.push_back(v);
  }
  if (seg_x_.empty())
    throw InputError(src + ": no segment inside the corridor [" + FormatValue(opts_.start_m) + ", " +
                     FormatValue(opts_.end_m) + "]");
  segment_.Assign(seg_x_.data(), seg_v_.data(), seg_x_.size());
}

void SpeedPlanner::AddHistory(const TseSnapshot& snapshot) {
  LoadSnapshot(snapshot);
  // Validate all lanes before mutating any tracker (Update cannot fail after LoadSnapshot
  // for valid data, but keep the lanes consistent regardless).
  std::vector<design::BottleneckTracker> backup = trackers_;
  try {
    for (auto& t : trackers_) t.Update(snapshot.time_s, segment_);
  } catch (...) {
    trackers_ = std::move(backup);
    throw;
  }
  last_time_ = snapshot.time_s;
}

Plan SpeedPlanner::Update(const TseSnapshot& latest, const std::vector<Ping>& pings,
                          double now) {
  Plan p;
  Update(latest, pings, now, &p);
  return p;
}

void SpeedPlanner::Update(const TseSnapshot& latest, const std::vector<Ping>& pings,
                          double now, Plan* out) {
  if (!std::isfinite(now)) throw InputError("planner: now is not finite");
  LoadSnapshot(latest);
  CheckFresh(latest, now, opts_);

  const std::size_t nl = opts_.lane_nums.size();
  const std::size_t n = grid_.size();
  out->published_at = now;
  out->tse_time_s = latest.time_s;
  out->grid_x = grid_;
  out->lanes.resize(nl);
  out->policy_queries = 0;
  out->planner = kind_;
  out->mpc_solves = 0;
  out->mpc_solve_ms = 0.0;
  out->fusion = FuseLanes(opts_, segment_, pings, now, &fused_);
  lane_profiles_.resize(nl);

  std::vector<design::BottleneckTracker> backup = trackers_;
  try {
    // Steps 2-4 per lane.
    std::vector<std::size_t> query_lanes;
    for (std::size_t li = 0; li < nl; ++li) {
      LanePlan& L = out->lanes[li];
      const FusedLane& F = fused_[li];
      design::SpeedProfile& prof = lane_profiles_[li];
      prof.Assign(F.x.data(), F.v.data(), F.x.size());
      L.lane_num = opts_.lane_nums[li];
      L.fusion_vehicles = F.vehicles;
      L.fusion_cells = F.cells_overridden;
      L.raw_mps.resize(n);
      L.fused_mps.resize(n);
      L.smoothed_mps.resize(n);
      L.density_veh_per_m.resize(n);
      L.target_mps.resize(n);
      L.max_headway.resize(n);
      segment_.Evaluate(grid_.data(), n, L.raw_mps.data());
      prof.Evaluate(grid_.data(), n, L.fused_mps.data());
      design::SmoothSpeed(opts_.smoothing, prof, grid_.data(), n, L.smoothed_mps.data());
      opts_.design.fd.DensityFromSpeed(L.fused_mps.data(), n, L.density_veh_per_m.data());
      L.bottleneck = trackers_[li].Update(latest.time_s, F.x.data(), F.v.data(), F.x.size());
      L.policy_queried = false;
      L.rho_b_veh_per_m = 0.0;
      L.obs_mps.clear();
      L.obs_outside_corridor = 0;
      L.mpc.reset();
      L.mpc_reused_from_lane = -1;
      if (kind_ == PlannerKind::kRl && L.bottleneck.standing_bottleneck_m)
        query_lanes.push_back(li);
    }

    if (kind_ == PlannerKind::kMpc) {
      PlanMpc(out);
      last_time_ = latest.time_s;
      ++updates_;
      return;
    }

    // Step 5: one batched policy query for the lanes with a standing bottleneck.
    const std::vector<double>& off = policy_->obs_positions_m();
    const std::size_t dim = off.size();
    std::vector<double> rho_b(query_lanes.size());
    if (!query_lanes.empty()) {
      obs_.resize(query_lanes.size() * dim);
      for (std::size_t q = 0; q < query_lanes.size(); ++q) {
        LanePlan& L = out->lanes[query_lanes[q]];
        const double x_bn = *L.bottleneck.standing_bottleneck_m;
        L.obs_mps.resize(dim);
        for (std::size_t j = 0; j < dim; ++j) {
          double x = x_bn + off[j];
          if (x < opts_.start_m || x > opts_.end_m) {
            ++L.obs_outside_corridor;
            x = std::clamp(x, opts_.start_m, opts_.end_m);
          }
          L.obs_mps[j] =
              design::SmoothSpeedAt(opts_.smoothing, lane_profiles_[query_lanes[q]], x);
          obs_[q * dim + j] = static_cast<float>(L.obs_mps[j]);
        }
      }
      policy_->Query(obs_.data(), query_lanes.size(), rho_b.data());
      out->policy_queries = 1;
    }

    // Step 5 (design) for every lane; lanes without a standing bottleneck get vbar.
    std::size_t q = 0;
    for (std::size_t li = 0; li < nl; ++li) {
      LanePlan& L = out->lanes[li];
      std::optional<double> x_bn;
      // Any positive rho_b is accepted without a bottleneck; the design ignores it.
      double rb = opts_.design.queue_density_veh_per_m;
      if (q < query_lanes.size() && query_lanes[q] == li) {
        x_bn = L.bottleneck.standing_bottleneck_m;
        rb = rho_b[q++];
        L.policy_queried = true;
        L.rho_b_veh_per_m = rb;
      }
      L.design = design::DesignTargetSpeed(opts_.design, grid_.data(), L.smoothed_mps.data(),
                                           L.density_veh_per_m.data(), n, x_bn, rb,
                                           L.target_mps.data(), L.max_headway.data());
    }
  } catch (...) {
    trackers_ = std::move(backup);
    throw;
  }
  last_time_ = latest.time_s;
  ++updates_;
}

void SpeedPlanner::PlanMpc(Plan* out) {
  const std::size_t n = grid_.size();
  for (std::size_t li = 0; li < out->lanes.size(); ++li) {
    LanePlan& L = out->lanes[li];
    L.design = design::DesignSummary();
    std::fill(L.max_headway.begin(), L.max_headway.end(), opts_.design.gap_elsewhere);
    // Same input, same QP, same plan: reuse an earlier lane's instead of solving again.
    for (std::size_t lj = 0; lj < li; ++lj) {
      const LanePlan& E = out->lanes[lj];
      if (E.mpc_reused_from_lane < 0 && E.smoothed_mps == L.smoothed_mps) {
        L.target_mps = E.target_mps;
        L.mpc = E.mpc;
        L.mpc->solve_ms = 0.0;  // nothing solved for this lane
        L.mpc_reused_from_lane = E.lane_num;
        break;
      }
    }
    if (L.mpc_reused_from_lane >= 0) continue;
    L.mpc = mpc_->Plan(grid_.data(), L.smoothed_mps.data(), n, L.target_mps.data());
    ++out->mpc_solves;
    out->mpc_solve_ms += L.mpc->solve_ms;
  }
}

}  // namespace vsl::planner
