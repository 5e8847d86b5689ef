// The action map of issue 26 ("no buffer" as an action) and the policy checks around it.
#include "src/control/buffer_policy.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <optional>

#include "src/control/control_options.h"
#include "src/util/input_error.h"

namespace vsl::control {
namespace {

using ::testing::HasSubstr;

TEST(RhoBOfAction, IsTheIdentityWithoutOffAndZeroAboveTheBuffers) {
  for (double a : {0.15, 0.2, 0.3, 0.31, 0.45})
    EXPECT_EQ(RhoBOfAction(a, std::nullopt), a);  // bit for bit
  const std::optional<double> off = 0.3;
  EXPECT_EQ(RhoBOfAction(0.15, off), 0.15);
  EXPECT_EQ(RhoBOfAction(0.3, off), 0.3);  // the top of the buffers still buffers
  // ... also as the float32 action a policy or a constant sends (0.3f > 0.3).
  const double top = static_cast<float>(0.3);
  EXPECT_EQ(RhoBOfAction(top, off), top);
  const double above = std::nextafter(static_cast<float>(0.3), 1.0f);
  EXPECT_EQ(RhoBOfAction(above, off), 0.0);
  EXPECT_EQ(RhoBOfAction(0.32, off), 0.0);  // the top of the range: "off"
}

// A policy with "off" in its range, as an archive with rho_b_off_above is.
class OffPolicy : public BufferPolicy {
 public:
  explicit OffPolicy(double out, std::optional<double> off_above = 0.3)
      : out_(out), off_above_(off_above) {}
  const std::vector<double>& obs_positions_m() const override { return obs_; }
  double rho_b_min() const override { return 0.15; }
  double rho_b_max() const override { return 0.32; }
  std::optional<double> rho_b_off_above() const override { return off_above_; }
  void Query(const float*, std::size_t batch, double* rho_b) override {
    for (std::size_t i = 0; i < batch; ++i) rho_b[i] = RhoBOfAction(out_, off_above_);
  }
  std::string Describe() const override { return "off policy"; }

 private:
  double out_;
  std::optional<double> off_above_;
  std::vector<double> obs_ = {0.0};
};

TEST(ScaledPolicy, ScalesTheOffThresholdAndKeepsOffAtZero) {
  auto inner = std::make_shared<OffPolicy>(0.32);
  ScaledPolicy p(inner, 4.0);
  ASSERT_TRUE(p.rho_b_off_above().has_value());
  EXPECT_EQ(*p.rho_b_off_above(), 0.3 / 4.0);
  double r = -1.0;
  p.Query(nullptr, 1, &r);
  EXPECT_EQ(r, 0.0);
  ScaledPolicy q(std::make_shared<ConstantPolicy>(0.2), 4.0);
  EXPECT_FALSE(q.rho_b_off_above().has_value());
}

TEST(CheckPolicyCompatible, AcceptsConstantOffAndChecksTheOffThreshold) {
  ControlOptions o;
  ConstantPolicy off(0.0);
  EXPECT_NO_THROW(CheckPolicyCompatible(off, o, "constant:off"));
  EXPECT_EQ(off.Describe(), "constant off (no buffer)");
  double r = -1.0;
  off.Query(nullptr, 1, &r);
  EXPECT_EQ(r, 0.0);
  EXPECT_NO_THROW(CheckPolicyCompatible(OffPolicy(0.2), o, "p"));
  for (double bad : {0.1, 0.32, std::numeric_limits<double>::infinity()}) {
    try {
      CheckPolicyCompatible(OffPolicy(0.2, bad), o, "p.pt");
      FAIL() << bad;
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("p.pt: incompatible policy"));
      EXPECT_THAT(e.what(), HasSubstr("rho_b_off_above"));
    }
  }
  EXPECT_THROW(CheckPolicyCompatible(ConstantPolicy(-0.1), o, "c"), InputError);
}

}  // namespace
}  // namespace vsl::control
