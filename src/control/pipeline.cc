#include "src/control/pipeline.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "src/design/kernel_smoothing.h"
#include "src/util/input_error.h"

namespace vsl::control {

const char* TargetModeName(TargetMode m) { return m == TargetMode::kMpc ? "mpc" : "design"; }

std::size_t Plan::sites() const {
  std::size_t n = 0;
  for (const LanePlan& l : lanes) n += l.sites.size();
  return n;
}

ControlPipeline::ControlPipeline(ControlOptions opts, TargetMode mode,
                                 std::vector<double> obs_positions_m)
    : opts_(std::move(opts)), mode_(mode), obs_positions_(std::move(obs_positions_m)) {
  opts_.Validate();
  for (std::size_t i = 0; i < obs_positions_.size(); ++i)
    if (!std::isfinite(obs_positions_[i]) ||
        (i > 0 && !(obs_positions_[i] > obs_positions_[i - 1])))
      throw InputError(
          "control pipeline: observation offsets must be finite and strictly "
          "increasing, got " +
          FormatValue(obs_positions_[i]) + " at index " + std::to_string(i));
  if (mode_ == TargetMode::kMpc) mpc_ = std::make_unique<MpcPlanner>(opts_.mpc);
  if (opts_.guard.enabled) {
    try {
      guard_ = design::SiteGainBound(opts_.guard.site);
    } catch (const InputError& e) {
      throw InputError(std::string("guard.enabled: the sites' parameters: ") + e.what());
    }
  }
  grid_ = opts_.Grid();
  const double h = opts_.locate.frontier_spacing_m;
  if (h > 0.0)
    for (double x = opts_.start_m + 0.5 * h; x < opts_.end_m; x += h) id_x_.push_back(x);
  id_v_.resize(id_x_.size());
  if (opts_.zone_inputs.enabled)
    zone_ = ZoneEstimator(opts_.zone_inputs, opts_.design.fd.rho_max_veh_per_m);
  Reset();
}

ControlPipeline::~ControlPipeline() = default;
ControlPipeline::ControlPipeline(ControlPipeline&&) noexcept = default;
ControlPipeline& ControlPipeline::operator=(ControlPipeline&&) noexcept = default;

void ControlPipeline::Reset() {
  trackers_.clear();
  for (std::size_t i = 0; i < opts_.lane_nums.size(); ++i) trackers_.emplace_back(opts_.bottleneck);
  last_time_.reset();
  updates_ = 0;
  on_since_.assign(opts_.lane_nums.size(), std::nullopt);
  zone_sums_.assign(opts_.lane_nums.size(), ZoneSums{});
  zone_last_now_.reset();
}

ControlPipeline::State ControlPipeline::state() const {
  State s;
  SaveState(&s);
  return s;
}

void ControlPipeline::SaveState(State* s) const {
  s->history.resize(trackers_.size());
  s->tracker_updates.resize(trackers_.size());
  for (std::size_t i = 0; i < trackers_.size(); ++i) {
    s->history[i] = trackers_[i].history();
    s->tracker_updates[i] = trackers_[i].updates();
  }
  s->last_time_s = last_time_;
  s->updates = updates_;
  s->buffer_on_since_s = on_since_;
  s->zone_sums = zone_sums_;
  s->zone_last_now_s = zone_last_now_;
}

void ControlPipeline::Restore(const State& s) {
  if (s.history.size() != trackers_.size() || s.tracker_updates.size() != trackers_.size())
    throw InputError("control pipeline: a restored state has " + std::to_string(s.history.size()) +
                     " lanes, the pipeline " + std::to_string(trackers_.size()));
  for (std::size_t i = 0; i < trackers_.size(); ++i)
    trackers_[i].Restore(s.history[i], s.tracker_updates[i]);
  last_time_ = s.last_time_s;
  updates_ = s.updates;
  if (s.buffer_on_since_s.size() == trackers_.size()) on_since_ = s.buffer_on_since_s;
  if (s.zone_sums.size() == trackers_.size()) {
    zone_sums_ = s.zone_sums;
  } else {
    zone_sums_.assign(trackers_.size(), ZoneSums{});
  }
  zone_last_now_ = s.zone_last_now_s;
}

void ControlPipeline::LoadSnapshot(const TseSnapshot& s) {
  // Named only in messages: building the name here would copy the source every update.
  auto src = [&s] { return s.source.empty() ? std::string("tse snapshot") : s.source; };
  if (!std::isfinite(s.time_s)) throw InputError(src() + ": time_s is not finite");
  if (last_time_ && !(s.time_s > *last_time_))
    throw InputError(src() + ": snapshot time_s = " + FormatValue(s.time_s) +
                     " is not after the previous update (time_s = " + FormatValue(*last_time_) +
                     ")");
  if (s.position_m.size() != s.speed_mps.size())
    throw InputError(src() + ": " + std::to_string(s.position_m.size()) + " positions but " +
                     std::to_string(s.speed_mps.size()) + " speeds");
  seg_x_.clear();
  seg_v_.clear();
  for (std::size_t j = 0; j < s.position_m.size(); ++j) {
    const double x = s.position_m[j], v = s.speed_mps[j];
    if (!std::isfinite(x) || !std::isfinite(v) || v < 0.0 || v > opts_.max_speed_mps)
      throw InputError(src() + ": segment " + std::to_string(j) + " (position " + FormatValue(x) +
                       ", speed " + FormatValue(v) + "): need finite values and speed in [0, " +
                       "planner.max_speed_mps = " + FormatValue(opts_.max_speed_mps) + "]");
    if (j > 0 && !(x > s.position_m[j - 1]))
      throw InputError(src() + ": segment positions must increase strictly, got " +
                       FormatValue(s.position_m[j - 1]) + " then " + FormatValue(x));
    if (x < opts_.start_m || x > opts_.end_m) continue;
    seg_x_.push_back(x);
    seg_v_.push_back(v);
  }
  if (seg_x_.empty())
    throw InputError(src() + ": no segment inside the corridor [" + FormatValue(opts_.start_m) +
                     ", " + FormatValue(opts_.end_m) + "]");
  segment_.Assign(seg_x_.data(), seg_v_.data(), seg_x_.size());
}

void ControlPipeline::AddHistory(const TseSnapshot& snapshot) {
  LoadSnapshot(snapshot);
  std::vector<design::BottleneckTracker> backup = trackers_;
  try {
    if (!id_x_.empty()) segment_.Evaluate(id_x_.data(), id_x_.size(), id_v_.data());
    for (auto& t : trackers_) {
      if (id_x_.empty()) {
        t.Update(snapshot.time_s, segment_);
      } else {
        t.Update(snapshot.time_s, id_x_.data(), id_v_.data(), id_x_.size());
      }
    }
  } catch (...) {
    trackers_ = std::move(backup);
    throw;
  }
  last_time_ = snapshot.time_s;
}

void ControlPipeline::ObserveAt(std::size_t li, double x_bn, double* obs) const {
  for (std::size_t j = 0; j < obs_positions_.size(); ++j) {
    const double x = std::clamp(x_bn + obs_positions_[j], opts_.start_m, opts_.end_m);
    obs[j] = design::SmoothSpeedAt(opts_.smoothing, lane_profiles_[li], x);
  }
}

double ControlPipeline::DensityOnGrid(const LanePlan& lane, double x) const {
  const std::vector<double>& d = lane.density_veh_per_m;
  const std::size_t n = grid_.size();
  if (n == 1) return d[0];
  // Linear on the grid (the grid is strictly increasing, start_m .. end_m).
  std::size_t k =
      static_cast<std::size_t>(std::upper_bound(grid_.begin(), grid_.end(), x) - grid_.begin());
  k = std::clamp<std::size_t>(k, 1, n - 1);
  const double w = (x - grid_[k - 1]) / (grid_[k] - grid_[k - 1]);
  return (1.0 - w) * d[k - 1] + w * d[k];
}

void ControlPipeline::ObserveDensityAt(const LanePlan& lane, double x_bn, double* rho) const {
  for (std::size_t j = 0; j < obs_positions_.size(); ++j)
    rho[j] = DensityOnGrid(lane, std::clamp(x_bn + obs_positions_[j], opts_.start_m, opts_.end_m));
}

// Step 5a for one lane: known sites, then identified standing bottlenecks away from them.
void ControlPipeline::Sites(LanePlan* L, std::size_t li) {
  const LocateOptions& loc = opts_.locate;
  std::size_t n = 0;
  auto add = [&](double x, bool known) {
    if (L->sites.size() <= n) L->sites.emplace_back();
    Site& s = L->sites[n++];
    s.x_m = x;
    s.known = known;
    s.rho_b_veh_per_m = 0.0;
    s.design = design::DesignSummary{};
    s.guard_open = true;
    s.obs_mps.resize(obs_positions_.size());
    s.obs_density.resize(obs_positions_.size());
    s.obs_outside_corridor = 0;
    for (double off : obs_positions_)
      if (x + off < opts_.start_m || x + off > opts_.end_m) ++s.obs_outside_corridor;
    ObserveAt(li, x, s.obs_mps.data());
    ObserveDensityAt(*L, x, s.obs_density.data());
  };
  // Known heads inside the corridor (one outside it cannot be designed on this grid).
  for (double x : loc.known_m)
    if (x >= opts_.start_m && x <= opts_.end_m) add(x, true);
  const std::size_t n_known = n;
  if (loc.identify) {
    for (const design::TrackedFrontier& f : L->bottleneck.frontiers) {
      if (f.type != design::FrontierType::kStanding) continue;
      const double x = f.mean_position_m;
      bool matched = false;
      for (std::size_t k = 0; k < n_known && !matched; ++k)
        matched = std::abs(x - L->sites[k].x_m) <= loc.known_match_m;
      if (!matched) add(x, false);
    }
  }
  L->sites.resize(n);
  std::sort(L->sites.begin(), L->sites.end(),
            [](const Site& a, const Site& b) { return a.x_m < b.x_m; });
}

void ControlPipeline::ZoneInputs(const std::vector<Ping>& pings, double now, bool restart,
                                 std::size_t li, LanePlan* L) {
  const int lane = opts_.lane_nums[li];
  ZoneSums sums = restart ? ZoneSums{} : zone_sums_[li];
  // New pings: after the previous update's now (each ping counts once), else the window's.
  const double since = restart ? now - opts_.fusion_window_s : *zone_last_now_;
  double k_sum = 0.0;
  std::size_t used = 0;
  for (const Ping& p : pings) {
    if (p.lane != lane || !(p.time_s <= now) || !zone_.Inside(p.position_m)) continue;
    if (restart ? !(p.time_s >= since) : !(p.time_s > since)) continue;
    if (!(std::isfinite(p.gap_m) && p.gap_m >= 0.0 && p.gap_m <= opts_.max_gap_m)) continue;
    if (!(std::isfinite(p.speed_mps) && p.speed_mps >= 0.0)) continue;
    const double k = DensityOfGap(opts_, p.gap_m);
    zone_.Add(p.speed_mps, k, &sums);
    k_sum += k;
    ++used;
  }
  zone_next_[li] = sums;
  L->zone_pings = used;
  L->zone_severity = zone_.Severity(sums);
  L->zone_capacity_veh_per_s = zone_.Capacity(L->zone_severity);
  if (used > 0) {
    L->zone_density_veh_per_m = k_sum / static_cast<double>(used);
  } else {
    // No fresh gap: the lane's density estimate at the zone's middle.
    L->zone_density_veh_per_m =
        DensityOnGrid(*L, 0.5 * (zone_.zone().start_m + zone_.zone().end_m));
  }
}

void ControlPipeline::Observe(const TseSnapshot& latest, const std::vector<Ping>& pings, double now,
                              Plan* out, const std::vector<double>* density) {
  if (!std::isfinite(now)) throw InputError("planner: now is not finite");
  LoadSnapshot(latest);
  CheckFresh(latest, now, opts_.max_snapshot_age_s);
  const std::size_t nl = opts_.lane_nums.size();
  const std::size_t n = grid_.size();
  if (density != nullptr && density->size() != n)
    throw std::logic_error("control pipeline: " + std::to_string(density->size()) +
                           " oracle densities for a grid of " + std::to_string(n));
  out->published_at = now;
  out->tse_time_s = latest.time_s;
  out->grid_x = grid_;
  out->lanes.resize(nl);
  out->mode = mode_;
  out->policy_queries = 0;
  out->mpc_solves = 0;
  out->mpc_solve_ms = 0.0;
  out->guard = guard_;
  out->fusion = FuseLanes(opts_, segment_, pings, now, &fused_, &fusion_scratch_);
  lane_profiles_.resize(nl);
  const bool zone = opts_.zone_inputs.enabled;
  // Zone inputs: the sums start again at the first update and after a gap (header).
  const bool zone_restart =
      zone && (!zone_last_now_ || (opts_.max_snapshot_age_s > 0.0 &&
                                   now - *zone_last_now_ > opts_.max_snapshot_age_s));
  out->zone_note.clear();
  if (zone_restart)
    out->zone_note = zone_last_now_
                         ? "zone inputs: " + FormatValue(now - *zone_last_now_) +
                               " s since the last update (more than planner.max_snapshot_age_s):"
                               " the zone's running estimate starts again"
                         : "zone inputs: no earlier update (a planner restart): the zone's "
                           "running estimate starts from the calibrated law";
  if (zone) zone_next_.resize(nl);

  backup_ = trackers_;  // copy-assigned: reuses the storage of the last update's backup
  try {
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
      L.target_mps.assign(n, 0.0);
      L.max_headway.assign(n, opts_.design.gap_elsewhere);
      segment_.Evaluate(grid_.data(), n, L.raw_mps.data());
      prof.Evaluate(grid_.data(), n, L.fused_mps.data());
      design::SmoothSpeed(opts_.smoothing, prof, grid_.data(), n, L.smoothed_mps.data());
      if (density != nullptr) {
        std::copy(density->begin(), density->end(), L.density_veh_per_m.begin());
      } else {
        opts_.design.fd.DensityFromSpeed(L.fused_mps.data(), n, L.density_veh_per_m.data());
        // The density channel (fusion.h): the gaps' density where AVs drove.
        if (!F.cell_density.empty())
          for (std::size_t i = 0; i < n; ++i) {
            const double k = F.cell_density[FusionCellOf(opts_, grid_[i])];
            if (std::isfinite(k)) L.density_veh_per_m[i] = k;
          }
      }
      if (zone) ZoneInputs(pings, now, zone_restart, li, &L);
      const design::SpeedProfile& idp =
          opts_.locate.identify_on == IdentifyOn::kFused ? prof : segment_;
      if (id_x_.empty()) {
        L.bottleneck = trackers_[li].Update(latest.time_s, idp);
      } else {
        idp.Evaluate(id_x_.data(), id_x_.size(), id_v_.data());
        L.bottleneck =
            trackers_[li].Update(latest.time_s, id_x_.data(), id_v_.data(), id_x_.size());
      }
      L.mpc.reset();
      L.mpc_reused_from_lane = -1;
      L.design = design::DesignSummary{};
      if (mode_ == TargetMode::kDesign) {
        Sites(&L, li);
      } else {
        L.sites.clear();
      }
      L.policy_queried = false;
      L.guard_open = true;
      L.rho_b_veh_per_m = 0.0;
      if (L.sites.empty()) {
        L.obs_mps.clear();
        L.obs_outside_corridor = 0;
      } else {
        L.obs_mps = L.sites.back().obs_mps;
        L.obs_outside_corridor = L.sites.back().obs_outside_corridor;
      }
    }
  } catch (...) {
    trackers_.swap(backup_);
    throw;
  }
  last_time_ = latest.time_s;
  ++updates_;
  if (zone) {
    zone_sums_.swap(zone_next_);
    zone_last_now_ = now;
  }
}

void ControlPipeline::SiteObservations(const Plan& plan, std::vector<float>* obs, bool with_density,
                                       bool with_zone) const {
  const std::size_t n = obs_positions_.size();
  const std::size_t dim = (with_density ? 2 * n : n) + (with_zone ? kZoneInputs : 0);
  obs->resize(plan.sites() * dim);
  std::size_t r = 0;
  for (const LanePlan& L : plan.lanes)
    for (const Site& s : L.sites) {
      float* row = obs->data() + r * dim;
      for (std::size_t j = 0; j < n; ++j) row[j] = static_cast<float>(s.obs_mps[j]);
      if (with_density)
        for (std::size_t j = 0; j < n; ++j) row[n + j] = static_cast<float>(s.obs_density[j]);
      if (with_zone) {
        float* z = row + (with_density ? 2 * n : n);
        z[0] = static_cast<float>(L.zone_capacity_veh_per_s);
        z[1] = static_cast<float>(L.zone_density_veh_per_m);
      }
      ++r;
    }
}

void ControlPipeline::Design(const double* rho_b, std::size_t n_rho, Plan* out) {
  if (mode_ == TargetMode::kMpc) {
    PlanMpc(out);
    return;
  }
  if (n_rho != out->sites())
    throw std::logic_error("control pipeline: " + std::to_string(n_rho) + " rho_b for " +
                           std::to_string(out->sites()) + " sites");
  const std::size_t n = grid_.size();
  site_target_.resize(n);
  site_headway_.resize(n);
  std::size_t r = 0;
  const double now = out->published_at;
  const design::DesignOptions& base = opts_.design;
  for (std::size_t li = 0; li < out->lanes.size(); ++li) {
    LanePlan& L = out->lanes[li];
    if (L.sites.empty()) {
      // No site: vbar and the gap of the open road (DesignTargetSpeed's no-bottleneck case).
      L.design = design::DesignTargetSpeed(
          base, grid_.data(), L.smoothed_mps.data(), L.density_veh_per_m.data(), n, std::nullopt,
          base.queue_density_veh_per_m, L.target_mps.data(), L.max_headway.data());
      on_since_[li].reset();
      continue;
    }
    const design::DesignOptions* o = &base;
    if (base.switch_on_s > 0.0) {
      // Header, "Gradual switch-on": the floor falls from gamma (a buffer's first update).
      const double g = base.fd.gamma_mps;
      const double f =
          on_since_[li] ? std::clamp((now - *on_since_[li]) / base.switch_on_s, 0.0, 1.0) : 0.0;
      gradual_ = base;
      gradual_.min_target_speed_mps =
          std::max(base.min_target_speed_mps, g - f * (g - base.min_target_speed_mps));
      o = &gradual_;
    }
    bool any_buffer = false;
    // Header, "Guard": the same decision at every site (they share the parameters).
    const bool open = !guard_ || guard_->positive();
    for (std::size_t k = 0; k < L.sites.size(); ++k, ++r) {
      Site& s = L.sites[k];
      s.rho_b_veh_per_m = rho_b[r];
      s.guard_open = open;
      int* hw = k == 0 ? L.max_headway.data() : site_headway_.data();
      double* tg = k == 0 ? L.target_mps.data() : site_target_.data();
      s.design = design::DesignTargetSpeed(*o, grid_.data(), L.smoothed_mps.data(),
                                           L.density_veh_per_m.data(), n, s.x_m,
                                           open ? rho_b[r] : 0.0, tg, hw);
      if (!open) s.design.status = design::DesignStatus::kGuardClosed;
      any_buffer = any_buffer || s.design.has_buffer();
      if (k > 0) {
        for (std::size_t i = 0; i < n; ++i) {
          L.target_mps[i] = std::min(L.target_mps[i], site_target_[i]);
          L.max_headway[i] = std::max(L.max_headway[i], site_headway_[i]);
        }
      }
    }
    if (!any_buffer)
      on_since_[li].reset();
    else if (!on_since_[li])
      on_since_[li] = now;
    L.design = L.sites.back().design;
    L.policy_queried = true;
    L.guard_open = open;
    L.rho_b_veh_per_m = L.sites.back().rho_b_veh_per_m;
  }
}

void ControlPipeline::Update(const TseSnapshot& latest, const std::vector<Ping>& pings, double now,
                             BufferPolicy* policy, Plan* out) {
  // The policy may throw on a bad output: the trackers must not keep this update then.
  const State before = state();
  Observe(latest, pings, now, out);
  out->policy_note.clear();
  try {
    const std::size_t rows = out->sites();
    rho_rows_.assign(rows, 0.0);
    if (mode_ == TargetMode::kDesign && rows > 0) {
      if (policy == nullptr) throw std::logic_error("control pipeline: no policy");
      const bool with_density = policy->observes_density();
      const bool with_zone = policy->observes_zone();
      if (with_zone && !opts_.zone_inputs.enabled)
        throw InputError(policy->Describe() +
                         ": the policy observes the zone inputs; the planner needs "
                         "planner.zone_inputs = true and its [zone_inputs]");
      if (policy->input_dim() != policy->row_width())
        throw std::logic_error(
            "control pipeline: a policy with observation memory is queried "
            "through control::WithMemory");
      row_lane_.clear();
      for (std::size_t li = 0; li < out->lanes.size(); ++li)
        row_lane_.insert(row_lane_.end(), out->lanes[li].sites.size(), li);
      out->policy_note = policy->BeginUpdate(now, opts_.max_snapshot_age_s, row_lane_);
      SiteObservations(*out, &obs_rows_, with_density, with_zone);
      policy->Query(obs_rows_.data(), rows, rho_rows_.data());
      out->policy_queries = 1;
    }
    Design(rho_rows_.data(), rows, out);
  } catch (...) {
    Restore(before);
    throw;
  }
}

Plan ControlPipeline::Update(const TseSnapshot& latest, const std::vector<Ping>& pings, double now,
                             BufferPolicy* policy) {
  Plan p;
  Update(latest, pings, now, policy, &p);
  return p;
}

void ControlPipeline::PlanMpc(Plan* out) {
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

}  // namespace vsl::control
