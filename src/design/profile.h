// Speed profile of the Target Design module (paper, section "Kernel Smoothing"): the
// enhanced TSE is a set of discrete pairs (x_j, v_j), j in J (INRIX segment centres,
// eq. E:inrix_seg), which is turned into a continuous profile v(x) by linear
// interpolation between the knots and constant extrapolation outside [x_0, x_{J-1}].
//
// The profile also caches the cumulative integral of v at the knots so that
// Integral(a, b) is exact and O(log J); the uniform kernel (eq. desire) uses it.
#ifndef VSL_SRC_DESIGN_PROFILE_H_
#define VSL_SRC_DESIGN_PROFILE_H_

#include <cstddef>
#include <utility>
#include <vector>

namespace vsl::design {

// Throws vsl::InputError unless x[0..n) is strictly increasing and x, v are finite.
// `what` names the offending input in the message (e.g. "tse.position_m").
void ValidateProfileData(const double* x, const double* v, std::size_t n, const char* what);

class SpeedProfile {
 public:
  SpeedProfile() = default;
  // Knots x_j (m, strictly increasing) and values v_j (m/s, finite; negative values are
  // not rejected, the profile type is also used for densities). At least one knot.
  // Throws vsl::InputError on invalid input.
  SpeedProfile(std::vector<double> x, std::vector<double> v);
  // Pairs (x_j, v_j) in any order; sorted by x here. Duplicate positions are rejected.
  static SpeedProfile FromPairs(std::vector<std::pair<double, double>> pairs);

  // Replaces the knots, reusing the existing capacity (no allocation once the profile
  // has held n knots): the hot-path form used by the environment every step.
  void Assign(const double* x, const double* v, std::size_t n);

  // v(x): linear interpolation, constant extrapolation. Requires !empty().
  double operator()(double x) const;
  // out[i] = v(xq[i]); xq in any order (sorted queries are not faster).
  void Evaluate(const double* xq, std::size_t nq, double* out) const;
  // Exact integral of v over [a, b] (a <= b; constant extrapolation outside the knots).
  double Integral(double a, double b) const;

  std::size_t size() const { return x_.size(); }
  bool empty() const { return x_.empty(); }
  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& v() const { return v_; }
  double front_x() const { return x_.front(); }
  double back_x() const { return x_.back(); }
  // F(x) = integral of v over [x_0, x] (negative for x < x_0), exact.
  double Primitive(double x) const { return PrimitiveInPiece(x, Piece(x)); }
  // Same with the piece index k = Piece(x) already known (hot loops walk k forward).
  double PrimitiveInPiece(double x, std::size_t k) const;
  // Index k of the piece [x_k, x_{k+1}] that contains x (clamped to [0, size()-2]);
  // 0 for a single-knot profile.
  std::size_t Piece(double x) const;

 private:
  void BuildCumulative();
  std::vector<double> x_;
  std::vector<double> v_;
  std::vector<double> cum_;  // cum_[k] = integral of v over [x_0, x_k]
};

}  // namespace vsl::design

#endif  // VSL_SRC_DESIGN_PROFILE_H_
