#include "src/design/bottleneck_identification.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "src/util/input_error.h"

namespace vsl::design {
namespace {

[[noreturn]] void Bad(const std::string& prefix, const char* field, double value,
                      const char* rule) {
  FailOption(prefix, field, value, rule);
}

void CheckTimes(const std::vector<FrontierSnapshot>& history) {
  for (std::size_t i = 0; i < history.size(); ++i) {
    if (!std::isfinite(history[i].time_s) ||
        (i > 0 && !(history[i].time_s > history[i - 1].time_s))) {
      std::ostringstream os;
      os << "bottleneck history: update times must be finite and strictly increasing, got "
         << "time_s = " << history[i].time_s << " at update " << i;
      throw InputError(os.str());
    }
  }
}

}  // namespace

void FrontierOptions::Validate(const std::string& prefix) const {
  auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!pos(congested_speed_mps))
    Bad(prefix, "congested_speed_mps", congested_speed_mps, "finite and > 0");
  if (!pos(min_speed_drop_mps))
    Bad(prefix, "min_speed_drop_mps", min_speed_drop_mps, "finite and > 0");
  if (persistence_updates < 2) Bad(prefix, "persistence_updates", persistence_updates, ">= 2");
  if (!nonneg(standing_tolerance_m))
    Bad(prefix, "standing_tolerance_m", standing_tolerance_m, "finite and >= 0");
  if (!pos(max_match_distance_m))
    Bad(prefix, "max_match_distance_m", max_match_distance_m, "finite and > 0");
  if (!pos(min_shock_speed_mps))
    Bad(prefix, "min_shock_speed_mps", min_shock_speed_mps, "finite and > 0");
  if (!nonneg(shock_residual_tolerance_m))
    Bad(prefix, "shock_residual_tolerance_m", shock_residual_tolerance_m, "finite and >= 0");
}

const char* FrontierTypeName(FrontierType t) {
  switch (t) {
    case FrontierType::kTransient:
      return "transient";
    case FrontierType::kStanding:
      return "standing";
    case FrontierType::kShockwave:
      return "shockwave";
  }
  return "transient";
}

void FindFrontiers(const FrontierOptions& opts, const double* x, const double* v, std::size_t n,
                   std::vector<Frontier>* out) {
  out->clear();
  // Pair (j, j+1): congested upstream side and a jump up of at least the drop (PeMS).
  auto is_frontier = [&](std::size_t j) {
    return v[j] < opts.congested_speed_mps && v[j + 1] - v[j] >= opts.min_speed_drop_mps;
  };
  for (std::size_t j = 0; j + 1 < n; ++j) {
    if (!is_frontier(j)) continue;
    // Staircase: keep the most downstream pair of a run sharing knots (queue head).
    if (j + 2 < n && is_frontier(j + 1)) continue;
    Frontier f;
    f.position_m = 0.5 * (x[j] + x[j + 1]);
    f.upstream_speed_mps = v[j];
    f.downstream_speed_mps = v[j + 1];
    f.upstream_index = j;
    out->push_back(f);
  }
}

std::vector<Frontier> FindFrontiers(const FrontierOptions& opts, const SpeedProfile& v) {
  std::vector<Frontier> out;
  FindFrontiers(opts, v.x().data(), v.v().data(), v.size(), &out);
  return out;
}

BottleneckReport ClassifyFrontiers(const FrontierOptions& opts,
                                   const std::vector<FrontierSnapshot>& history) {
  BottleneckReport report;
  ClassifyScratch scratch;
  ClassifyFrontiers(opts, history, &report, &scratch);
  return report;
}

void ClassifyFrontiers(const FrontierOptions& opts, const std::vector<FrontierSnapshot>& history,
                       BottleneckReport* report, ClassifyScratch* sc) {
  CheckTimes(history);
  report->frontiers.clear();
  report->standing_bottleneck_m.reset();
  if (history.empty()) return;
  const std::size_t k_max = static_cast<std::size_t>(opts.persistence_updates);
  const std::size_t m = std::min(k_max, history.size());
  const std::size_t first = history.size() - m;
  const FrontierSnapshot& newest = history.back();
  const std::size_t nt = newest.frontiers.size();

  // Track i: (time, position), newest first, at points[i * m ..], len[i] of them (at most
  // one per update of the window); alive[i]: still extendable backwards.
  std::vector<std::pair<double, double>>& points = sc->points;
  std::vector<std::size_t>& len = sc->len;
  std::vector<char>& alive = sc->alive;
  points.resize(nt * m);
  len.assign(nt, 1);
  alive.assign(nt, 1);
  for (std::size_t i = 0; i < nt; ++i)
    points[i * m] = {newest.time_s, newest.frontiers[i].position_m};
  auto back = [&](std::size_t i) { return points[i * m + len[i] - 1]; };
  using Pair = ClassifyScratch::Pair;
  std::vector<Pair>& pairs = sc->pairs;
  for (std::size_t s = history.size() - 1; s-- > first;) {
    const auto& fr = history[s].frontiers;
    pairs.clear();
    for (std::size_t i = 0; i < nt; ++i) {
      if (!alive[i]) continue;
      for (std::size_t j = 0; j < fr.size(); ++j) {
        const double d = std::abs(fr[j].position_m - back(i).second);
        if (d <= opts.max_match_distance_m) pairs.push_back({d, i, j});
      }
    }
    // Greedy one-to-one matching, nearest first; ties broken by index (deterministic).
    std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
      if (a.d != b.d) return a.d < b.d;
      if (a.track != b.track) return a.track < b.track;
      return a.frontier < b.frontier;
    });
    std::vector<char>& matched_track = sc->matched_track;
    std::vector<char>& used = sc->used;
    matched_track.assign(nt, 0);
    used.assign(fr.size(), 0);
    for (const Pair& p : pairs) {
      if (matched_track[p.track] || used[p.frontier]) continue;
      matched_track[p.track] = 1;
      used[p.frontier] = 1;
      points[p.track * m + len[p.track]++] = {history[s].time_s, fr[p.frontier].position_m};
    }
    for (std::size_t i = 0; i < nt; ++i) alive[i] = alive[i] && matched_track[i];
  }

  for (std::size_t i = 0; i < nt; ++i) {
    const std::pair<double, double>* tr = points.data() + i * m;  // newest first
    const std::size_t n = len[i];
    TrackedFrontier out;
    out.position_m = tr[0].second;
    out.age_updates = static_cast<int>(n);
    const double k = static_cast<double>(n);
    double mt = 0.0, mx = 0.0, lo = tr[0].second, hi = lo;
    for (std::size_t q = 0; q < n; ++q) {
      const auto& [t, x] = tr[q];
      mt += t;
      mx += x;
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
    mt /= k;
    mx /= k;
    out.mean_position_m = mx;
    double stt = 0.0, stx = 0.0;
    for (std::size_t q = 0; q < n; ++q) {
      const auto& [t, x] = tr[q];
      stt += (t - mt) * (t - mt);
      stx += (t - mt) * (x - mx);
    }
    const double c = n >= 2 ? stx / stt : 0.0;  // LS speed, m/s
    out.speed_mps = c;
    if (n == k_max) {
      if (hi - lo <= opts.standing_tolerance_m) {
        out.type = FrontierType::kStanding;
      } else {
        double ss = 0.0;
        bool upstream_steps = true;
        for (std::size_t q = 0; q < n; ++q) {
          const double r = tr[q].second - mx - c * (tr[q].first - mt);
          ss += r * r;
          // tr is newest first: chronological step = tr[q].x - tr[q+1].x.
          if (q + 1 < n && tr[q].second - tr[q + 1].second > opts.standing_tolerance_m) {
            upstream_steps = false;
          }
        }
        const double rms = std::sqrt(ss / k);
        if (c <= -opts.min_shock_speed_mps && upstream_steps &&
            rms <= opts.shock_residual_tolerance_m) {
          out.type = FrontierType::kShockwave;
        }
      }
    }
    report->frontiers.push_back(out);
  }
  for (const TrackedFrontier& f : report->frontiers) {
    if (f.type == FrontierType::kStanding) report->standing_bottleneck_m = f.mean_position_m;
  }
}

BottleneckReport IdentifyBottlenecks(const FrontierOptions& opts,
                                     const std::vector<TimedProfile>& history) {
  std::vector<FrontierSnapshot> snaps;
  const std::size_t k_max = static_cast<std::size_t>(std::max(opts.persistence_updates, 1));
  const std::size_t first = history.size() > k_max ? history.size() - k_max : 0;
  for (std::size_t i = 0; i < history.size(); ++i) {
    if (i < first) {
      snaps.push_back({history[i].time_s, {}});  // only its time is checked
      continue;
    }
    if (history[i].speed.empty()) throw InputError("bottleneck history: empty profile");
    snaps.push_back({history[i].time_s, FindFrontiers(opts, history[i].speed)});
  }
  return ClassifyFrontiers(opts, snaps);
}

BottleneckTracker::BottleneckTracker(const FrontierOptions& opts) : opts_(opts) {
  opts_.Validate();
}

const BottleneckReport& BottleneckTracker::Update(double time_s, const double* x, const double* v,
                                                  std::size_t n) {
  ValidateProfileData(x, v, n, "bottleneck tracker profile");
  if (!std::isfinite(time_s) || (!history_.empty() && !(time_s > history_.back().time_s))) {
    std::ostringstream os;
    os << "bottleneck tracker: update times must be finite and strictly increasing, got "
       << "time_s = " << time_s;
    if (!history_.empty()) os << " after " << history_.back().time_s;
    throw InputError(os.str());
  }
  // The oldest snapshot's storage is reused for the newest once the window is full (no
  // allocation per update; the same history).
  const std::size_t k_max = static_cast<std::size_t>(opts_.persistence_updates);
  FrontierSnapshot snap;
  if (history_.size() >= k_max) {
    snap = std::move(history_.front());
    history_.erase(history_.begin());
  }
  snap.time_s = time_s;
  FindFrontiers(opts_, x, v, n, &snap.frontiers);
  history_.push_back(std::move(snap));
  ++updates_;
  ClassifyFrontiers(opts_, history_, &report_, &scratch_);
  return report_;
}

const BottleneckReport& BottleneckTracker::Update(double time_s, const SpeedProfile& speed) {
  if (speed.empty()) throw InputError("bottleneck tracker: empty profile");
  return Update(time_s, speed.x().data(), speed.v().data(), speed.size());
}

void BottleneckTracker::Restore(std::vector<FrontierSnapshot> history, std::size_t updates) {
  const std::size_t k_max = static_cast<std::size_t>(opts_.persistence_updates);
  if (history.size() > k_max || history.size() > updates)
    throw InputError("bottleneck tracker: a restored history holds " +
                     std::to_string(history.size()) + " updates, more than K = " +
                     std::to_string(k_max) + " or the update count " + std::to_string(updates));
  report_ = ClassifyFrontiers(opts_, history);  // also checks the times
  history_ = std::move(history);
  updates_ = updates;
}

void BottleneckTracker::Reset() {
  history_.clear();
  report_ = BottleneckReport{};
  updates_ = 0;
}

}  // namespace vsl::design
