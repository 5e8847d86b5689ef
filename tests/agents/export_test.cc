// TorchScript export: reload with torch::jit::load, match the trained network to 1e-5,
// attributes present, bounds respected, loadable from Python.
#include "agents/export.h"

#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "agents/checkpoint.h"
#include "agents/policy.h"
#include "src/util/input_error.h"

namespace vsl::agents {
namespace {
namespace fs = std::filesystem;

ExportInput MakeInput(const PolicyOptions& o) {
  torch::manual_seed(4);
  ActorCritic p(4, 0.02, 0.12, o);
  // Non-trivial normalizer statistics (observations in m/s) and weights.
  p->UpdateObsStats(torch::rand({200, 4}) * 30.0);
  {
    torch::NoGradGuard ng;
    for (auto& t : p->parameters()) t.add_(torch::randn_like(t) * 0.3);
  }
  ExportInput in;
  in.policy = p.ptr();
  in.obs_positions_m = {-2000, -1500, -1000, -500};
  in.rho_b_min = 0.02;
  in.rho_b_max = 0.12;
  in.config = "[train]\nseed = 4\n";
  in.created_by = "export_test";
  return in;
}

class ExportTest : public ::testing::TestWithParam<int> {};

TEST_P(ExportTest, RoundTripMatchesNetworkAndHasAttributes) {
  PolicyOptions o;
  o.hidden_sizes = {16, 8};
  if (GetParam() == 1) {
    o.activation = "relu";
    o.shared_trunk = true;
  }
  if (GetParam() == 2) o.hidden_sizes = {};
  const ExportInput in = MakeInput(o);
  const std::string path =
      (fs::temp_directory_path() / ("vsl_export_" + std::to_string(GetParam()) + ".pt")).string();
  TorchScriptExporter().Export(in, path);
  torch::jit::Module m = torch::jit::load(path);
  torch::manual_seed(8);
  const torch::Tensor obs = torch::rand({64, 4}) * 35.0;
  torch::Tensor expected;
  {
    torch::NoGradGuard ng;
    expected = in.policy->DeterministicAction(in.policy->NormalizeObs(obs));
  }
  const torch::Tensor got = m.forward({obs}).toTensor();
  ASSERT_EQ(got.sizes(), (std::vector<int64_t>{64, 1}));
  EXPECT_EQ(got.scalar_type(), torch::kFloat32);
  EXPECT_LE((got.squeeze(1) - expected).abs().max().item<double>(), 1e-5);
  // Attributes (DESIGN.md section 7).
  EXPECT_EQ(m.attr("format_version").toInt(), 1);
  EXPECT_TRUE(torch::equal(m.attr("obs_positions_m").toTensor(),
                           torch::tensor({-2000.0, -1500.0, -1000.0, -500.0}, torch::kFloat64)));
  EXPECT_DOUBLE_EQ(m.attr("rho_b_min").toDouble(), 0.02);
  EXPECT_DOUBLE_EQ(m.attr("rho_b_max").toDouble(), 0.12);
  EXPECT_EQ(m.attr("config").toStringRef(), in.config);
  EXPECT_EQ(m.attr("created_by").toStringRef(), "export_test");
  // Extreme observations stay within the bounds.
  const torch::Tensor wild = m.forward({torch::randn({32, 4}) * 1e4}).toTensor();
  EXPECT_GE(wild.min().item<float>(), 0.02f);
  EXPECT_LE(wild.max().item<float>(), 0.12f);
  // A wrongly shaped input is rejected.
  EXPECT_THROW(m.forward({torch::zeros({2, 3})}), std::exception);
  fs::remove(path);
}

INSTANTIATE_TEST_SUITE_P(Architectures, ExportTest, ::testing::Values(0, 1, 2));

// An empty directory under the temporary one.
fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// The checkpoint architecture of in (its obs points, its action range).
PolicyArch ArchOf(const ExportInput& in, const PolicyOptions& o) {
  PolicyArch arch;
  arch.obs_dim = 4;
  arch.action_low = in.rho_b_min;
  arch.action_high = in.rho_b_max;
  arch.obs_positions_m = in.obs_positions_m;
  arch.options = o;
  return arch;
}

TEST(Export, FromCheckpointAndRunDirectory) {
  const fs::path dir = FreshDir("vsl_export_rundir");
  PolicyOptions o;
  o.hidden_sizes = {8};
  const ExportInput in = MakeInput(o);
  const PolicyArch arch = ArchOf(in, o);
  TrainingState st;
  st.config_text = "[agent]\nhidden_sizes = [8]\n";
  WriteCheckpoint((dir / "ckpt_3.pt").string(), arch, *in.policy, nullptr, st);
  const std::string resolved = ResolveCheckpointPath(dir.string());
  EXPECT_EQ(resolved, (dir / "ckpt_3.pt").string());
  const ExportInput loaded = LoadExportInput(resolved, "vsl test");
  EXPECT_EQ(loaded.config, st.config_text);
  const std::string out = (dir / "policy.pt").string();
  TorchScriptExporter().Export(loaded, out);
  torch::jit::Module m = torch::jit::load(out);
  const torch::Tensor obs = torch::rand({5, 4}) * 30.0;
  torch::NoGradGuard ng;
  const torch::Tensor expected = in.policy->DeterministicAction(in.policy->NormalizeObs(obs));
  EXPECT_LE((m.forward({obs}).toTensor().squeeze(1) - expected).abs().max().item<double>(),
            1e-5);
  fs::create_directories(dir / "empty");
  EXPECT_THROW(ResolveCheckpointPath((dir / "empty").string()), InputError);
  fs::remove_all(dir);
}

// Issue 26: a checkpoint trained with "off" in its range ([action] off_band_veh_per_m > 0)
// exports rho_b_off_above = the config's rho_b_max; one without it exports no attribute.
TEST(Export, OffBandOfTheTrainingConfigBecomesRhoBOffAbove) {
  const fs::path dir = FreshDir("vsl_export_off");
  PolicyOptions o;
  o.hidden_sizes = {8};
  ExportInput in = MakeInput(o);
  in.rho_b_max = 0.1 + 0.02;  // the env's top: rho_b_max + off_band
  const PolicyArch arch = ArchOf(in, o);
  TrainingState st;
  st.config_text = "[action]\nrho_b_max_veh_per_m = 0.1\noff_band_veh_per_m = 0.02\n";
  WriteCheckpoint((dir / "ckpt_1.pt").string(), arch, *in.policy, nullptr, st);
  const ExportInput loaded = LoadExportInput((dir / "ckpt_1.pt").string(), "vsl test");
  ASSERT_TRUE(loaded.rho_b_off_above.has_value());
  EXPECT_EQ(*loaded.rho_b_off_above, 0.1);
  TorchScriptExporter().Export(loaded, (dir / "policy.pt").string());
  torch::jit::Module m = torch::jit::load((dir / "policy.pt").string());
  EXPECT_EQ(m.attr("rho_b_off_above").toDouble(), 0.1);
  EXPECT_EQ(m.attr("rho_b_max").toDouble(), 0.1 + 0.02);
  // A band that disagrees with the checkpoint's range is refused.
  st.config_text = "[action]\nrho_b_max_veh_per_m = 0.1\noff_band_veh_per_m = 0.03\n";
  WriteCheckpoint((dir / "ckpt_2.pt").string(), arch, *in.policy, nullptr, st);
  EXPECT_THROW(LoadExportInput((dir / "ckpt_2.pt").string(), "t"), InputError);
  // Without the band: no attribute.
  st.config_text = "[action]\nrho_b_max_veh_per_m = 0.12\n";
  WriteCheckpoint((dir / "ckpt_3.pt").string(), arch, *in.policy, nullptr, st);
  const ExportInput plain = LoadExportInput((dir / "ckpt_3.pt").string(), "t");
  EXPECT_FALSE(plain.rho_b_off_above.has_value());
  TorchScriptExporter().Export(plain, (dir / "plain.pt").string());
  EXPECT_FALSE(torch::jit::load((dir / "plain.pt").string()).hasattr("rho_b_off_above"));
  fs::remove_all(dir);
}

TEST(Export, RejectsInconsistentInput) {
  PolicyOptions o;
  ExportInput in = MakeInput(o);
  in.obs_positions_m.pop_back();
  EXPECT_THROW(TorchScriptExporter().Export(in, "/tmp/vsl_never.pt"), InputError);
  EXPECT_FALSE(fs::exists("/tmp/vsl_never.pt"));
}

// Python interpreter with torch, or "" (Debian's python3-torch lives under /usr/bin/python3;
// a python3 earlier in PATH may lack it).
std::string PythonWithTorch() {
  for (const char* py : {"/usr/bin/python3", "python3"}) {
    const std::string cmd = std::string(py) + " -c 'import torch' >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return py;
  }
  return "";
}

TEST(Export, LoadsInPython) {
  const std::string py = PythonWithTorch();
  if (py.empty()) GTEST_SKIP() << "no python3 with torch (Debian python3-torch) found";
  PolicyOptions o;
  const ExportInput in = MakeInput(o);
  const std::string path = (fs::temp_directory_path() / "vsl_export_py.pt").string();
  TorchScriptExporter().Export(in, path);
  const std::string cmd =
      py + " -c \"import torch; m=torch.jit.load('" + path +
      "'); y=m(torch.zeros(2, m.obs_positions_m.numel())); "
      "print(tuple(y.shape), m.format_version, m.rho_b_min, m.rho_b_max, m.created_by, "
      "bool(((y >= m.rho_b_min) & (y <= m.rho_b_max)).all()))\" 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof(buf), p)) out += buf;
  const int rc = pclose(p);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_EQ(out, "(2, 1) 1 0.02 0.12 export_test True\n");
  fs::remove(path);
}

}  // namespace
}  // namespace vsl::agents
