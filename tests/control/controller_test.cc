#include "src/control/controller.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "src/util/input_error.h"

namespace vsl::control {
namespace {

using ::testing::HasSubstr;

TEST(ControllerRegistry, ParsesEveryName) {
  EXPECT_EQ(ParseController("none", "--c").kind, ControllerKind::kNone);
  EXPECT_FALSE(ParseController("none", "--c").plans());
  EXPECT_EQ(ParseController("sweep", "--c").kind, ControllerKind::kSweep);
  const ControllerSpec p = ParseController("policy", "--c");
  EXPECT_EQ(p.kind, ControllerKind::kPolicy);
  EXPECT_TRUE(p.needs_policy());
  EXPECT_EQ(p.target_mode(), TargetMode::kDesign);
  const ControllerSpec m = ParseController("mpc", "--c");
  EXPECT_EQ(m.kind, ControllerKind::kMpc);
  EXPECT_EQ(m.target_mode(), TargetMode::kMpc);
  EXPECT_FALSE(m.needs_policy());
  const ControllerSpec c = ParseController("constant:0.26", "--c");
  EXPECT_EQ(c.kind, ControllerKind::kConstant);
  EXPECT_DOUBLE_EQ(c.rho_b, 0.26);
  EXPECT_EQ(c.name, "constant:0.26");
  EXPECT_EQ(c.tag(), "constant_0.26");
  // The printed name is the value that runs, in its shortest exact form.
  EXPECT_EQ(ParseController("constant:0.2600", "--c").name, "constant:0.26");
}

TEST(ControllerRegistry, BadInputNamesTheToken) {
  for (const char* bad : {"planner", "rl", "constant:", "constant:-1", "constant:0", "constant:abc",
                          "constant:nan", "constant:0.1x", "", "None"}) {
    try {
      ParseController(bad, "--controller");
      FAIL() << "accepted '" << bad << "'";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("--controller")) << bad;
      EXPECT_THAT(e.what(), HasSubstr(std::string("'") + bad + "'")) << e.what();
    }
  }
  try {
    ParseControllers({"none", "policy", "none"}, "--baseline");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("'none' given twice"));
  }
}

TEST(ControllerRegistry, SweepCoversTheBoundsEvenly) {
  const ControllerSpec s = ParseController("sweep", "--c");
  const std::vector<ControllerSpec> v = ExpandSweep(s, 0.15, 0.30, 16, "eval.sweep_points");
  ASSERT_EQ(v.size(), 16u);
  EXPECT_DOUBLE_EQ(v.front().rho_b, 0.15);
  EXPECT_DOUBLE_EQ(v.back().rho_b, 0.30);
  EXPECT_EQ(v[1].name, "constant:0.16");
  for (size_t k = 1; k < v.size(); ++k) {
    EXPECT_EQ(v[k].kind, ControllerKind::kConstant);
    EXPECT_NEAR(v[k].rho_b - v[k - 1].rho_b, 0.01, 1e-6);
  }
  // Anything but a sweep is itself.
  EXPECT_EQ(ExpandSweep(ParseController("mpc", "--c"), 0.1, 0.2, 3, "k").size(), 1u);
  EXPECT_THROW(ExpandSweep(s, 0.15, 0.30, 1, "eval.sweep_points"), InputError);
  EXPECT_THROW(ExpandSweep(s, 0.30, 0.15, 4, "eval.sweep_points"), InputError);
}

TEST(ControllerRegistry, ConstantOutsideTheBoundsIsRefused) {
  CheckConstantInBounds(ParseController("constant:0.2", "--c"), 0.15, 0.3, "action bounds");
  CheckConstantInBounds(ParseController("sweep", "--c"), 0.15, 0.3, "action bounds");
  try {
    CheckConstantInBounds(ParseController("constant:0.335", "--c"), 0.15, 0.3, "action bounds");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("constant:0.335"));
    EXPECT_THAT(e.what(), HasSubstr("[0.15, 0.3]"));
  }
}

// Issue 26: "no buffer" as a controller.
TEST(ControllerRegistry, ConstantOffIsNoBuffer) {
  const ControllerSpec off = ParseController("constant:off", "--c");
  EXPECT_EQ(off.kind, ControllerKind::kConstant);
  EXPECT_TRUE(off.off());
  EXPECT_EQ(off.rho_b, 0.0);
  EXPECT_EQ(off.name, "constant:off");
  EXPECT_EQ(off.tag(), "constant_off");
  EXPECT_TRUE(off.plans());
  EXPECT_FALSE(ParseController("constant:0.2", "--c").off());
  // Inside any bounds (it is not a density), and a sweep adds it only when asked.
  CheckConstantInBounds(off, 0.15, 0.3, "action bounds");
  const ControllerSpec s = ParseController("sweep", "--c");
  EXPECT_EQ(ExpandSweep(s, 0.15, 0.30, 4, "k").size(), 4u);
  const std::vector<ControllerSpec> v = ExpandSweep(s, 0.15, 0.30, 4, "k", /*with_off=*/true);
  ASSERT_EQ(v.size(), 5u);
  EXPECT_EQ(v.back().name, "constant:off");
  EXPECT_TRUE(v.back().off());
  EXPECT_THROW(ParseControllers({"constant:off", "constant:off"}, "--c"), InputError);
}

TEST(ControllerRegistry, BadOffTokensNameTheToken) {
  for (const char* bad :
       {"constant:of", "constant:off:1", "constant:OFF", "constant: off", "off"}) {
    try {
      ParseController(bad, "--controller");
      FAIL() << "accepted '" << bad << "'";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr(std::string("'") + bad + "'")) << e.what();
    }
  }
}

}  // namespace
}  // namespace vsl::control
