#include "src/design/profile.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "src/util/input_error.h"

namespace vsl::design {

void ValidateProfileData(const double* x, const double* v, std::size_t n, const char* what) {
  if (n == 0) throw InputError(std::string(what) + ": empty profile (need >= 1 point)");
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(v[i])) {
      std::ostringstream os;
      os << what << ": non-finite value at index " << i << " (x = " << x[i] << ", value = " << v[i]
         << ")";
      throw InputError(os.str());
    }
    if (i > 0 && !(x[i] > x[i - 1])) {
      std::ostringstream os;
      os << what << ": positions must be strictly increasing, got x[" << i - 1 << "] = " << x[i - 1]
         << " and x[" << i << "] = " << x[i];
      throw InputError(os.str());
    }
  }
}

SpeedProfile::SpeedProfile(std::vector<double> x, std::vector<double> v)
    : x_(std::move(x)), v_(std::move(v)) {
  if (x_.size() != v_.size()) {
    std::ostringstream os;
    os << "profile: " << x_.size() << " positions but " << v_.size() << " values";
    throw InputError(os.str());
  }
  ValidateProfileData(x_.data(), v_.data(), x_.size(), "profile");
  BuildCumulative();
}

SpeedProfile SpeedProfile::FromPairs(std::vector<std::pair<double, double>> pairs) {
  std::sort(pairs.begin(), pairs.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<double> x(pairs.size()), v(pairs.size());
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    x[i] = pairs[i].first;
    v[i] = pairs[i].second;
  }
  return SpeedProfile(std::move(x), std::move(v));
}

void SpeedProfile::Assign(const double* x, const double* v, std::size_t n) {
  ValidateProfileData(x, v, n, "profile");
  x_.assign(x, x + n);
  v_.assign(v, v + n);
  BuildCumulative();
}

void SpeedProfile::BuildCumulative() {
  cum_.resize(x_.size());
  cum_[0] = 0.0;
  for (std::size_t k = 1; k < x_.size(); ++k) {
    cum_[k] = cum_[k - 1] + 0.5 * (v_[k - 1] + v_[k]) * (x_[k] - x_[k - 1]);
  }
}

std::size_t SpeedProfile::Piece(double x) const {
  const std::size_t n = x_.size();
  if (n < 2) return 0;
  // First knot > x, minus one; clamped to a valid piece.
  const auto it = std::upper_bound(x_.begin(), x_.end(), x);
  std::size_t k = static_cast<std::size_t>(it - x_.begin());
  k = k == 0 ? 0 : k - 1;
  return std::min(k, n - 2);
}

double SpeedProfile::operator()(double x) const {
  if (x <= x_.front()) return v_.front();
  if (x >= x_.back()) return v_.back();
  const std::size_t k = Piece(x);
  const double t = (x - x_[k]) / (x_[k + 1] - x_[k]);
  return v_[k] + t * (v_[k + 1] - v_[k]);
}

void SpeedProfile::Evaluate(const double* xq, std::size_t nq, double* out) const {
  const std::size_t n = x_.size();
  if (n < 2) {
    for (std::size_t i = 0; i < nq; ++i) out[i] = (*this)(xq[i]);
    return;
  }
  // operator()'s arithmetic; on ascending queries the piece index walks forward instead
  // of a search (the same k as Piece(x)), searching again when xq descends.
  std::size_t k = 0;
  double prev = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < nq; ++i) {
    const double x = xq[i];
    if (x <= x_.front()) {
      out[i] = v_.front();
    } else if (x >= x_.back()) {
      out[i] = v_.back();
    } else {
      if (!(x >= prev)) k = Piece(x);
      prev = x;
      while (k < n - 2 && x_[k + 1] <= x) ++k;
      const double t = (x - x_[k]) / (x_[k + 1] - x_[k]);
      out[i] = v_[k] + t * (v_[k + 1] - v_[k]);
    }
  }
}

double SpeedProfile::PrimitiveInPiece(double x, std::size_t k) const {
  // Extended linearly (constant v) outside the knots.
  if (x <= x_.front()) return (x - x_.front()) * v_.front();
  if (x >= x_.back()) return cum_.back() + (x - x_.back()) * v_.back();
  const double t = (x - x_[k]) / (x_[k + 1] - x_[k]);
  const double vx = v_[k] + t * (v_[k + 1] - v_[k]);
  return cum_[k] + 0.5 * (v_[k] + vx) * (x - x_[k]);
}

double SpeedProfile::Integral(double a, double b) const { return Primitive(b) - Primitive(a); }

}  // namespace vsl::design
