#include "src/tse/speed_filling.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "src/tse/frontier_tracking.h"
#include "src/util/input_error.h"

namespace vsl::tse {
namespace {

// Linear interpolation of (x, w) at s using only the centres inside [a, b] (constant at the
// ends of that set; the centre nearest to the middle of [a, b] when the set is empty).
double PieceValue(const double* x, const double* w, std::size_t n, double a, double b, double s) {
  std::size_t lo = n, hi = 0;
  for (std::size_t j = 0; j < n; ++j) {
    if (x[j] >= a && x[j] <= b) {
      lo = std::min(lo, j);
      hi = std::max(hi, j);
    }
  }
  if (lo == n) {
    const double mid = 0.5 * (a + b);
    std::size_t best = 0;
    for (std::size_t j = 1; j < n; ++j)
      if (std::abs(x[j] - mid) < std::abs(x[best] - mid)) best = j;
    return w[best];
  }
  if (s <= x[lo]) return w[lo];
  if (s >= x[hi]) return w[hi];
  std::size_t k = lo;
  while (k + 1 < hi && x[k + 1] < s) ++k;
  const double t = (s - x[k]) / (x[k + 1] - x[k]);
  return (1.0 - t) * w[k] + t * w[k + 1];
}

}  // namespace

void FillOptions::Validate(const std::string& prefix) const {
  if (!(std::isfinite(max_match_distance_m) && max_match_distance_m > 0.0))
    FailOption(prefix, "max_match_distance_m", max_match_distance_m, "finite and > 0");
  if (!(std::isfinite(new_frontier_speed_mps) && new_frontier_speed_mps >= 0.0))
    FailOption(prefix, "new_frontier_speed_mps", new_frontier_speed_mps, "finite and >= 0");
}

void FillPredictedSpeeds(const design::FrontierOptions& fo, const FillOptions& o, const double* x,
                         const double* v, const uint8_t* predicted_flags, std::size_t n,
                         double* out, FillReport* report) {
  const std::vector<double> e = SegmentEdges(x, n);
  std::vector<design::Frontier> cur;
  design::FindFrontiers(fo, x, v, n, &cur);
  std::vector<std::size_t> pred;
  for (std::size_t j = 0; j + 1 < n; ++j)
    if (predicted_flags[j]) pred.push_back(j);

  // 1. Slots: the congested run ending at each current frontier.
  const std::size_t nc = cur.size();
  std::vector<std::size_t> tail(nc), head(nc);
  for (std::size_t i = 0; i < nc; ++i) {
    const std::size_t j = cur[i].upstream_index;
    const std::size_t lo = i > 0 ? cur[i - 1].upstream_index + 1 : 0;
    std::size_t k = j;
    while (k > lo && v[k - 1] < fo.congested_speed_mps) --k;
    tail[i] = k;
    head[i] = j;
  }

  // 2. Links: nearest first, one-to-one, then order along the road preserved.
  struct Pair {
    double d;
    std::size_t i, p;
  };
  std::vector<Pair> pairs;
  for (std::size_t i = 0; i < nc; ++i)
    for (std::size_t q = 0; q < pred.size(); ++q) {
      const double d = std::abs(e[pred[q] + 1] - e[head[i] + 1]);
      if (d <= o.max_match_distance_m) pairs.push_back({d, i, q});
    }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
    if (a.d != b.d) return a.d < b.d;
    if (a.i != b.i) return a.i < b.i;
    return a.p < b.p;
  });
  std::vector<int> link(nc, -1), linked_pred(pred.size(), 0);
  for (const Pair& pr : pairs) {
    if (link[pr.i] >= 0 || linked_pred[pr.p]) continue;
    link[pr.i] = static_cast<int>(pr.p);
    linked_pred[pr.p] = 1;
  }
  int last = -1;
  for (std::size_t i = 0; i < nc; ++i) {
    if (link[i] < 0) continue;
    if (link[i] <= last) {
      linked_pred[link[i]] = 0;
      link[i] = -1;
      continue;
    }
    last = link[i];
  }

  // 5. Vanishing frontiers: the slot takes the interpolation of its surroundings.
  std::vector<double> w(v, v + n);
  FillReport rep;
  rep.current = static_cast<int>(nc);
  rep.predicted = static_cast<int>(pred.size());
  for (std::size_t i = 0; i < nc; ++i) {
    if (link[i] >= 0) {
      ++rep.linked;
      continue;
    }
    ++rep.vanished;
    if (o.vanish == VanishMode::kHold) continue;
    const std::size_t k = tail[i], j = head[i];
    const double right = v[j + 1];
    const double left = k > 0 ? v[k - 1] : right;
    const double xl = k > 0 ? x[k - 1] : x[k], xr = x[j + 1];
    for (std::size_t q = k; q <= j; ++q)
      w[q] = xr > xl ? left + (right - left) * (x[q] - xl) / (xr - xl) : right;
  }

  // 3. Anchors of the piecewise linear map source -> target (both non-decreasing).
  std::vector<double> src = {e[0]}, dst = {e[0]};
  for (std::size_t i = 0; i < nc; ++i) {
    if (link[i] < 0 && o.vanish == VanishMode::kDissolve) continue;
    const double shift = link[i] < 0 ? 0.0 : e[pred[link[i]] + 1] - e[head[i] + 1];
    const double st = e[tail[i]], sh = e[head[i] + 1];
    const double dt = std::clamp(st + shift, dst.back(), e[n]);
    const double dh = std::clamp(sh + shift, dt, e[n]);
    src.push_back(st);
    dst.push_back(dt);
    src.push_back(sh);
    dst.push_back(dh);
  }
  src.push_back(e[n]);
  dst.push_back(e[n]);

  // 4. Each target centre reads its piece's own speed array.
  for (std::size_t q = 0; q < n; ++q) {
    const double c = x[q];
    std::size_t r = 0;
    while (r + 2 < dst.size() && !(c < dst[r + 1])) ++r;
    double val;
    if (src[r + 1] > src[r] && dst[r + 1] > dst[r]) {
      const double s = src[r] + (c - dst[r]) / (dst[r + 1] - dst[r]) * (src[r + 1] - src[r]);
      val = PieceValue(x, w.data(), n, src[r], src[r + 1], s);
    } else {
      // A piece without source extent (two slots touching): the mean of the two centres
      // around its source point.
      std::size_t k = 0;
      while (k + 1 < n && x[k + 1] < src[r]) ++k;
      val = k + 1 < n ? 0.5 * (w[k] + w[k + 1]) : w[k];
    }
    out[q] = val;
  }

  // 6. Appearing frontiers.
  double fresh = o.new_frontier_speed_mps;
  if (nc > 0) {
    double s = 0.0;
    for (const auto& f : cur) s += f.upstream_speed_mps;
    fresh = s / static_cast<double>(nc);
  }
  for (std::size_t q = 0; q < pred.size(); ++q) {
    if (linked_pred[q]) continue;
    ++rep.appeared;
    const std::size_t j = pred[q];
    if (out[j] >= fo.congested_speed_mps) out[j] = fresh;
  }
  if (report) *report = rep;
}

}  // namespace vsl::tse
