// TorchScript policy contract (DESIGN.md section 7). The policies are built here with
// torch::jit::Module + define() + register_attribute, independent of the trainer.
#include "src/planner/policy.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <torch/script.h>
#include <unistd.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "src/control/control_options.h"
#include "src/control/pipeline.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

using ::testing::HasSubstr;

struct Spec {
  int64_t format_version = kPolicyFormatVersion;
  std::vector<double> obs = {-1000.0, -500.0, 0.0, 500.0};
  double lo = 0.05, hi = 0.3;
  int net_dim = -1;  // input width the network accepts (-1: obs.size())
  // forward body; y = obs @ w = mean(obs); default: clamp(hi - y / 100, lo, hi)
  std::string body =
      "    return torch.clamp(self.rho_b_max - y / 100.0, "
      "self.rho_b_min, self.rho_b_max)\n";
  bool with_config = true;
};

std::string Write(const Spec& s, const std::string& stem) {
  torch::jit::Module m("TestPolicy");
  m.register_attribute("format_version", c10::IntType::get(), c10::IValue(s.format_version));
  m.register_attribute("obs_positions_m", c10::TensorType::get(),
                       torch::tensor(s.obs, torch::kFloat64));
  m.register_attribute("rho_b_min", c10::FloatType::get(), c10::IValue(s.lo));
  m.register_attribute("rho_b_max", c10::FloatType::get(), c10::IValue(s.hi));
  if (s.with_config)
    m.register_attribute("config", c10::StringType::get(), c10::IValue(std::string("[x]")));
  m.register_attribute("created_by", c10::StringType::get(),
                       c10::IValue(std::string("policy_test")));
  const int dim = s.net_dim < 0 ? static_cast<int>(s.obs.size()) : s.net_dim;
  // A linear layer of the given width makes a wrong obs_dim fail like a real network.
  m.register_parameter("w", torch::ones({dim, 1}) / dim, false);
  m.define(
      "def forward(self, obs: Tensor) -> Tensor:\n"
      "    y = torch.matmul(obs, self.w)\n" +
      s.body);
  const std::string path =
      ::testing::TempDir() + "/policy_test_" + std::to_string(::getpid()) + "_" + stem + ".pt";
  m.save(path);
  return path;
}

std::string LoadError(const Spec& s, const std::string& stem) {
  try {
    TorchPolicy::Load(Write(s, stem));
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(PolicyTest, LoadsAndQueriesAValidPolicy) {
  const std::string path = Write(Spec{}, "valid");
  auto p = TorchPolicy::Load(path);
  EXPECT_EQ(p->format_version(), kPolicyFormatVersion);
  EXPECT_EQ(p->obs_positions_m(), (std::vector<double>{-1000, -500, 0, 500}));
  EXPECT_DOUBLE_EQ(p->rho_b_min(), 0.05);
  EXPECT_DOUBLE_EQ(p->rho_b_max(), 0.3);
  EXPECT_EQ(p->config(), "[x]");
  EXPECT_EQ(p->created_by(), "policy_test");
  const float obs[8] = {10, 10, 10, 10, 20, 20, 20, 20};
  double rho[2];
  p->Query(obs, 2, rho);
  EXPECT_NEAR(rho[0], 0.2, 1e-6);
  EXPECT_NEAR(rho[1], 0.1, 1e-6);
  EXPECT_EQ(p->queries(), 1u);
  EXPECT_THAT(p->Describe(), HasSubstr("4 obs points"));
}

TEST(PolicyTest, WrongFormatVersion) {
  Spec s;
  s.format_version = 2;
  EXPECT_THAT(LoadError(s, "fv"), HasSubstr("unsupported format_version 2"));
}

TEST(PolicyTest, MissingAttribute) {
  Spec s;
  s.with_config = false;
  EXPECT_THAT(LoadError(s, "noconfig"), HasSubstr("missing attribute 'config'"));
}

TEST(PolicyTest, ObsDimMismatch) {
  Spec s;
  s.net_dim = 6;  // network built for 6 inputs, 4 obs_positions_m
  EXPECT_THAT(LoadError(s, "dim"), HasSubstr("obs dim mismatch"));
}

TEST(PolicyTest, ObsPositionsMustBeSortedAndFinite) {
  Spec s;
  s.obs = {0.0, -500.0, 100.0, 200.0};
  EXPECT_THAT(LoadError(s, "unsorted"), HasSubstr("strictly increasing"));
  s.obs = {-500.0, std::numeric_limits<double>::quiet_NaN(), 100.0, 200.0};
  EXPECT_THAT(LoadError(s, "nan_obs"), HasSubstr("obs_positions_m[1] is not finite"));
}

TEST(PolicyTest, BoundsMustBeOrderedAndPositive) {
  Spec s;
  s.lo = 0.3;
  s.hi = 0.1;
  EXPECT_THAT(LoadError(s, "bounds"), HasSubstr("rho_b_min <= rho_b_max"));
}

TEST(PolicyTest, OutputOutOfBoundsOrNanAtTheProbe) {
  Spec s;
  s.body = "    return y * 0.0 + 0.9\n";  // above rho_b_max
  EXPECT_THAT(LoadError(s, "oob"), HasSubstr("outside [rho_b_min, rho_b_max]"));
  s.body = "    return y * float('nan')\n";
  EXPECT_THAT(LoadError(s, "nan"), HasSubstr("is not finite"));
  s.body = "    return torch.cat([y, y], dim=1)\n";  // [B, 2]
  EXPECT_THAT(LoadError(s, "shape"), HasSubstr("forward must return [3, 1]"));
}

TEST(PolicyTest, OutputCheckedOnEveryQuery) {
  Spec s;
  // In bounds for the probe (speeds 0..30), out of bounds for faster traffic.
  s.body = "    return torch.where(y > 40.0, y, torch.clamp(y, 0.05, 0.3))\n";
  auto p = TorchPolicy::Load(Write(s, "late"));
  const float fast[4] = {50, 50, 50, 50};
  double rho;
  try {
    p->Query(fast, 1, &rho);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("policy output 50"));
  }
}

TEST(PolicyTest, NotATorchScriptFile) {
  const std::string path = ::testing::TempDir() + "/policy_test_garbage.pt";
  FILE* f = std::fopen(path.c_str(), "w");
  std::fputs("not a zip", f);
  std::fclose(f);
  EXPECT_THROW(TorchPolicy::Load(path), InputError);
  EXPECT_THROW(TorchPolicy::Load("/nonexistent/policy.pt"), InputError);
}

// Issue 26: an archive says whether its range includes "off" (rho_b_off_above); the planner
// reads its outputs as the env read the actions (control::RhoBOfAction). Archives made
// before it have no such attribute and mean "no off".
TEST(PolicyTest, OffAboveIsReadAndOutputsAboveItMeanNoBuffer) {
  const std::string path = ::testing::TempDir() + "/policy_test_off.pt";
  WriteSyntheticPolicy(path, {-1000.0, 0.0}, 0.15, 0.32, 0.30);
  std::shared_ptr<TorchPolicy> p = TorchPolicy::Load(path);
  ASSERT_TRUE(p->rho_b_off_above().has_value());
  EXPECT_EQ(*p->rho_b_off_above(), 0.30);
  EXPECT_THAT(p->Describe(), ::testing::HasSubstr("off above 0.3"));
  control::ControlOptions o;
  control::CheckPolicyCompatible(*p, o, p->Describe());
  // Uniform 0 m/s -> the top 0.32 ("off" -> 0); 30 m/s -> 0.15; 15 m/s -> 0.235.
  const std::vector<float> obs = {0.0f, 0.0f, 30.0f, 30.0f, 15.0f, 15.0f};
  std::vector<double> rho(3, -1.0);
  p->Query(obs.data(), 3, rho.data());
  EXPECT_EQ(rho[0], 0.0);
  EXPECT_NEAR(rho[1], 0.15, 1e-6);
  EXPECT_NEAR(rho[2], 0.235, 1e-6);
  // Without the attribute (an old archive): the same outputs are densities.
  const std::string old = ::testing::TempDir() + "/policy_test_no_off.pt";
  WriteSyntheticPolicy(old, {-1000.0, 0.0}, 0.15, 0.32);
  std::shared_ptr<TorchPolicy> q = TorchPolicy::Load(old);
  EXPECT_FALSE(q->rho_b_off_above().has_value());
  q->Query(obs.data(), 3, rho.data());
  EXPECT_NEAR(rho[0], 0.32, 1e-6);
  // A threshold outside [rho_b_min, rho_b_max) is refused naming the attribute.
  for (double bad : {0.1, 0.32}) {
    WriteSyntheticPolicy(path, {-1000.0, 0.0}, 0.15, 0.32, bad);
    try {
      TorchPolicy::Load(path);
      FAIL() << bad;
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), ::testing::HasSubstr("incompatible policy"));
      EXPECT_THAT(e.what(), ::testing::HasSubstr("rho_b_off_above"));
    }
  }
}

TEST(PolicyTest, SyntheticPolicyHonoursTheContractAndDrivesThePlanner) {
  const std::string path = ::testing::TempDir() + "/policy_test_synth.pt";
  WriteSyntheticPolicy(path, {-2000.0, -1000.0, 0.0, 500.0}, 0.05, 0.3);
  std::shared_ptr<TorchPolicy> p = TorchPolicy::Load(path);
  control::ControlOptions o;
  o.design.queue_density_veh_per_m = 0.16;
  control::CheckPolicyCompatible(*p, o, p->Describe());
  control::ControlPipeline sp(o, control::TargetMode::kDesign, p->obs_positions_m());
  auto snap = [](double t) {
    control::TseSnapshot s;
    s.time_s = t;
    for (double x = 250.0; x < 15000.0; x += 500.0) {
      s.position_m.push_back(x);
      s.speed_mps.push_back(x >= 8000 && x <= 9000 ? 6.0 : 28.0);
    }
    return s;
  };
  sp.AddHistory(snap(1000));
  sp.AddHistory(snap(1060));
  const control::Plan plan = sp.Update(snap(1120), {}, 1120, p.get());
  EXPECT_EQ(p->queries(), 1u);
  for (const auto& L : plan.lanes) {
    ASSERT_TRUE(L.policy_queried);
    EXPECT_GE(L.rho_b_veh_per_m, 0.05);
    EXPECT_LE(L.rho_b_veh_per_m, 0.3);
  }
}

}  // namespace
}  // namespace vsl::planner
