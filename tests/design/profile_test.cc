#include "src/design/profile.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "src/util/input_error.h"

namespace vsl::design {
namespace {

TEST(SpeedProfile, InterpolatesLinearlyAndExtrapolatesConstant) {
  const SpeedProfile p({0.0, 100.0, 300.0}, {10.0, 30.0, 20.0});
  EXPECT_DOUBLE_EQ(p(0.0), 10.0);
  EXPECT_DOUBLE_EQ(p(50.0), 20.0);
  EXPECT_DOUBLE_EQ(p(100.0), 30.0);
  EXPECT_DOUBLE_EQ(p(200.0), 25.0);
  EXPECT_DOUBLE_EQ(p(-1e6), 10.0);
  EXPECT_DOUBLE_EQ(p(1e6), 20.0);
  const double xq[] = {-5.0, 150.0, 400.0};
  double out[3];
  p.Evaluate(xq, 3, out);
  EXPECT_DOUBLE_EQ(out[0], 10.0);
  EXPECT_DOUBLE_EQ(out[1], 27.5);
  EXPECT_DOUBLE_EQ(out[2], 20.0);
}

TEST(SpeedProfile, IntegralIsExactIncludingExtrapolation) {
  const SpeedProfile p({0.0, 100.0, 300.0}, {10.0, 30.0, 20.0});
  // Trapezoids: [0,100] -> 2000, [100,300] -> 5000.
  EXPECT_NEAR(p.Integral(0.0, 300.0), 7000.0, 1e-9);
  EXPECT_NEAR(p.Integral(50.0, 200.0), 0.5 * (20 + 30) * 50 + 0.5 * (30 + 25) * 100, 1e-9);
  EXPECT_NEAR(p.Integral(-100.0, 0.0), 1000.0, 1e-9);
  EXPECT_NEAR(p.Integral(300.0, 350.0), 1000.0, 1e-9);
  EXPECT_NEAR(p.Integral(120.0, 120.0), 0.0, 1e-12);
}

TEST(SpeedProfile, SingleKnotIsConstant) {
  const SpeedProfile p({5.0}, {12.0});
  EXPECT_DOUBLE_EQ(p(-3.0), 12.0);
  EXPECT_DOUBLE_EQ(p(30.0), 12.0);
  EXPECT_NEAR(p.Integral(0.0, 10.0), 120.0, 1e-12);
}

TEST(SpeedProfile, FromPairsSortsAndAssignReplaces) {
  const SpeedProfile p = SpeedProfile::FromPairs({{200.0, 5.0}, {0.0, 25.0}, {100.0, 15.0}});
  ASSERT_EQ(p.size(), 3u);
  EXPECT_DOUBLE_EQ(p.front_x(), 0.0);
  EXPECT_DOUBLE_EQ(p.back_x(), 200.0);
  EXPECT_DOUBLE_EQ(p(50.0), 20.0);
  SpeedProfile q = p;
  const double x[] = {0.0, 10.0};
  const double v[] = {1.0, 3.0};
  q.Assign(x, v, 2);
  EXPECT_EQ(q.size(), 2u);
  EXPECT_DOUBLE_EQ(q(5.0), 2.0);
  EXPECT_NEAR(q.Integral(0.0, 10.0), 20.0, 1e-12);
}

TEST(SpeedProfile, RejectsInvalidInput) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_THROW(SpeedProfile({}, {}), InputError);
  EXPECT_THROW(SpeedProfile({0.0, 1.0}, {1.0}), InputError);
  EXPECT_THROW(SpeedProfile({1.0, 0.0}, {1.0, 1.0}), InputError);
  EXPECT_THROW(SpeedProfile({0.0, 0.0}, {1.0, 1.0}), InputError);
  EXPECT_THROW(SpeedProfile({0.0, nan}, {1.0, 1.0}), InputError);
  EXPECT_THROW(SpeedProfile({0.0, 1.0}, {inf, 1.0}), InputError);
  EXPECT_THROW(SpeedProfile::FromPairs({{1.0, 2.0}, {1.0, 3.0}}), InputError);
  try {
    SpeedProfile({0.0, 2.0, 1.0}, {1.0, 1.0, 1.0});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("strictly increasing"), std::string::npos);
  }
}

// The branch-free pre-check passes every valid profile through and leaves the errors to
// the loop that names the first bad point, whichever comes first.
TEST(SpeedProfile, ValidationNamesTheFirstBadPoint) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  auto message = [](const std::vector<double>& x, const std::vector<double>& v) {
    try {
      ValidateProfileData(x.data(), v.data(), x.size(), "p");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("ok");
  };
  std::vector<double> x(300), v(300);
  for (std::size_t i = 0; i < x.size(); ++i) {
    x[i] = 10.0 * static_cast<double>(i) - 1000.0;
    v[i] = 30.0 - 0.01 * static_cast<double>(i);
  }
  EXPECT_EQ(message(x, v), "ok");
  std::vector<double> a = x, b = v;
  a[200] = a[199];  // not increasing at 200
  b[250] = inf;     // later: the first bad point is named
  EXPECT_EQ(message(a, b),
            "p: positions must be strictly increasing, got x[199] = 990 and x[200] = 990");
  a = x;
  b = v;
  b[37] = -inf;
  a[120] = nan;
  EXPECT_EQ(message(a, b), "p: non-finite value at index 37 (x = -630, value = -inf)");
  a = x;
  a[299] = -inf;
  EXPECT_EQ(message(a, v), "p: non-finite value at index 299 (x = -inf, value = 27.01)");
}

}  // namespace
}  // namespace vsl::design
