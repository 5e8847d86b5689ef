// A policy with observation memory (issue 27) end to end: the trained network with stacked
// rows, exported to TorchScript, loaded by the planner and queried through its memory over
// 20 updates, gives the C++ network's outputs on the rows the env would build; old archives
// keep their plain contract; `vsl plan` carries the memory across one-shot runs through its
// state file and reinitialises it after a gap longer than the staleness.
#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "agents/export.h"
#include "agents/policy.h"
#include "src/control/observation_memory.h"
#include "src/io/config.h"
#include "src/planner/one_shot.h"
#include "src/planner/policy.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

namespace fs = std::filesystem;

// The export of a network with K snapshots and A actions of memory over four offsets.
agents::ExportInput MemoryExport(agents::ActorCritic& net, int k, int a) {
  agents::ExportInput in;
  in.policy = net.ptr();
  in.obs_positions_m = {-2000, -1000, -500, 0};
  in.rho_b_min = 0.02;
  in.rho_b_max = 0.12;
  in.obs_snapshots = k;
  in.obs_actions = a;
  in.config = "[observation]\nmemory_snapshots = " + std::to_string(k) +
              "\nmemory_actions = " + std::to_string(a) + "\n";
  in.created_by = "memory_policy_test";
  return in;
}

TEST(MemoryPolicyExport, TorchScriptThroughTheMemoryMatchesTheNetworkOver20Steps) {
  constexpr int kN = 4, kK = 3, kA = 2, kDim = kK * kN + kA;
  torch::manual_seed(11);
  agents::PolicyOptions o;
  o.hidden_sizes = {16, 16};
  agents::ActorCritic net(kDim, 0.02, 0.12, o);
  net->UpdateObsStats(torch::rand({300, kDim}) * 30.0);
  {
    torch::NoGradGuard ng;
    for (auto& t : net->parameters()) t.add_(torch::randn_like(t) * 0.5);
  }
  agents::ExportInput in = MemoryExport(net, kK, kA);
  const std::string path = (fs::temp_directory_path() / "vsl_memory_policy.pt").string();
  agents::TorchScriptExporter().Export(in, path);
  // A wrong memory for the network is refused at export.
  agents::ExportInput bad = in;
  bad.obs_snapshots = 2;
  EXPECT_THROW(agents::TorchScriptExporter().Export(bad, path + ".bad"), InputError);

  std::shared_ptr<control::BufferPolicy> loaded = TorchPolicy::Load(path);
  EXPECT_EQ(loaded->memory(), (control::MemoryLayout{kK, kA}));
  EXPECT_EQ(loaded->input_dim(), static_cast<std::size_t>(kDim));
  EXPECT_NE(loaded->Describe().find("stacked 3 x 4 obs + 2 actions"), std::string::npos);
  std::shared_ptr<control::BufferPolicy> planner = control::WithMemory(loaded);
  // The reference: the env's ring and the C++ network, fed its own actions.
  control::ObservationMemory ring({kK, kA}, kN);
  std::vector<float> row(kDim);
  double max_diff = 0.0, spread_lo = 1.0, spread_hi = 0.0;
  for (int step = 0; step < 20; ++step) {
    float obs[kN];
    for (int j = 0; j < kN; ++j)
      obs[j] = static_cast<float>(15.0 + 12.0 * std::sin(0.4 * step + j));
    ring.PushSnapshot(obs);
    ring.Write(row.data());
    torch::Tensor x = torch::from_blob(row.data(), {1, kDim}, torch::kFloat32).clone();
    double want = 0.0;
    {
      torch::NoGradGuard ng;
      want = net->DeterministicAction(net->NormalizeObs(x)).item<double>();
    }
    double got = 0.0;
    planner->BeginUpdate(1000.0 + 60.0 * step, 300.0, {0});
    planner->Query(obs, 1, &got);
    max_diff = std::max(max_diff, std::abs(got - want));
    spread_lo = std::min(spread_lo, got);
    spread_hi = std::max(spread_hi, got);
    ring.PushAction(got);  // the action the planner designed with
  }
  EXPECT_LE(max_diff, 1e-6);
  EXPECT_GT(spread_hi - spread_lo, 1e-3);  // not vacuous: the outputs moved
  // The planner's memory holds what the ring holds.
  const auto& rows = dynamic_cast<control::MemoryPolicy&>(*planner).rows();
  ASSERT_EQ(rows.size(), 1u);
  std::vector<float> mine(kDim);
  rows[0].Write(mine.data());
  ring.Write(row.data());
  EXPECT_EQ(mine, row);
  fs::remove(path);
}

// The shipped memoryless policies keep the plain contract (queried as before issue 27), and
// the shipped default, trained with memory since issue 27 item 5, carries the layout of
// configs/default.toml (K = 4 snapshots, A = 4 actions) in its archive.
TEST(MemoryPolicyExport, ShippedPoliciesKeepTheirContracts) {
  for (const char* name : {"onelane", "tse"}) {
    const std::string p = std::string(VSL_SOURCE_DIR) + "/checkpoints/" + name + "/policy.pt";
    if (!fs::exists(p)) continue;
    std::shared_ptr<control::BufferPolicy> pol = TorchPolicy::Load(p);
    EXPECT_FALSE(pol->memory().on()) << name;
    EXPECT_EQ(pol->input_dim(), pol->obs_positions_m().size()) << name;
    EXPECT_EQ(control::WithMemory(pol).get(), pol.get()) << name;  // queried as before
  }
  const std::string p = std::string(VSL_SOURCE_DIR) + "/checkpoints/default/policy.pt";
  ASSERT_TRUE(fs::exists(p));
  std::shared_ptr<control::BufferPolicy> pol = TorchPolicy::Load(p);
  EXPECT_EQ(pol->memory(), (control::MemoryLayout{4, 4}));
  EXPECT_EQ(pol->input_dim(), pol->memory().Dim(pol->obs_positions_m().size()));
  EXPECT_NE(control::WithMemory(pol).get(), pol.get());  // wrapped: the planner keeps the rows
}

// The zone inputs (issue 27 item 5, session 11): an archive trained with them names them
// (obs_zone, obs_layout), its rows are two values wider, and a planner without
// planner.zone_inputs refuses it; the shipped default, trained without them, does not
// observe them (its contract is unchanged).
TEST(MemoryPolicyExport, ZoneInputsAreNamedInTheArchiveAndOldPoliciesStillLoad) {
  constexpr int kN = 4, kK = 2, kA = 1, kRow = kN + 2, kDim = kK * kRow + kA;
  torch::manual_seed(12);
  agents::PolicyOptions o;
  o.hidden_sizes = {8};
  agents::ActorCritic net(kDim, 0.02, 0.12, o);
  agents::ExportInput in = MemoryExport(net, kK, kA);
  in.obs_zone = true;
  const std::string path = (fs::temp_directory_path() / "vsl_zone_policy.pt").string();
  agents::TorchScriptExporter().Export(in, path);
  agents::ExportInput narrow = in;
  narrow.obs_zone = false;  // the network takes the zone inputs: a row without them is refused
  EXPECT_THROW(agents::TorchScriptExporter().Export(narrow, path + ".bad"), InputError);
  std::shared_ptr<control::BufferPolicy> loaded = TorchPolicy::Load(path);
  EXPECT_TRUE(loaded->observes_zone());
  EXPECT_FALSE(loaded->observes_density());
  EXPECT_EQ(loaded->row_width(), static_cast<std::size_t>(kRow));
  EXPECT_EQ(loaded->input_dim(), static_cast<std::size_t>(kDim));
  EXPECT_NE(loaded->Describe().find("zone inputs"), std::string::npos);
  torch::jit::Module m = torch::jit::load(path);
  const std::string layout = m.attr("obs_layout").toStringRef();
  EXPECT_NE(layout.find("q_cap_hat (veh/s), rho_zone (veh/m) with obs_zone"), std::string::npos)
      << layout;
  EXPECT_EQ(m.attr("obs_zone").toInt(), 1);
  // A planner without the zone inputs refuses it, naming the key.
  control::ControlOptions plain;
  plain.end_m = 15000.0;
  try {
    control::CheckPolicyCompatible(*loaded, plain, path);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("planner.zone_inputs"), std::string::npos) << e.what();
  }
  // The shipped default has no zone inputs (no obs_zone attribute: the old contract).
  const std::string def = std::string(VSL_SOURCE_DIR) + "/checkpoints/default/policy.pt";
  EXPECT_FALSE(TorchPolicy::Load(def)->observes_zone());
  EXPECT_FALSE(torch::jit::load(def).hasattr("obs_zone"));
  fs::remove(path);
}

constexpr double kT0 = 1700000000.0;

std::string WriteSnapshot(const std::string& name, double t, double queue_speed) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream f(path, std::ios::trunc);
  f.precision(12);
  f << "time_s,position_m,speed_mps\n";
  for (double x = 250.0; x < 15000.0; x += 500.0)
    f << t << "," << x << "," << (x >= 8000 && x <= 9000 ? queue_speed : 28.0) << "\n";
  return path;
}

std::string Slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

TEST(MemoryPolicyPlan, OneShotPlansCarryTheMemoryAndReinitialiseAfterStaleness) {
  // The default corridor's planner: a known head at 8600 m, a site at every update.
  io::Config cfg =
      io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/planner_default.toml");
  const control::ControlOptions opts = control::ParseControlOptions(cfg);
  ASSERT_GT(opts.max_snapshot_age_s, 0.0);
  std::vector<double> off;
  for (int i = 0; i <= 10; ++i) off.push_back(-2000.0 + 250.0 * i);
  const std::string pol = ::testing::TempDir() + "/memory_synthetic.pt";
  WriteSyntheticPolicy(pol, off, 0.05, 0.3, std::nullopt, {2, 1});
  const std::string state = ::testing::TempDir() + "/memory_state.txt";
  fs::remove(state);
  auto plan_at = [&](double t, double queue_speed, std::string* note) {
    // A fresh process each time: setup, pipeline and policy are new.
    const PlannerSetup setup = SetUpPlanner(opts, ParsePlanController("policy", true), pol);
    control::ControlPipeline pipeline = MakePlannerPipeline(opts, setup);
    OneShotRequest req;
    req.tse_path = WriteSnapshot("memory_tse.csv", t, queue_speed);
    req.now = t + 30.0;
    req.memory_state = state;
    const OneShotResult r = PlanOnce(pipeline, setup.policy.get(), opts, req);
    *note = r.plan.policy_note;
    return r.plan.lanes[0].sites.back().rho_b_veh_per_m;
  };
  std::string note;
  const double first = plan_at(kT0, 6.0, &note);
  EXPECT_EQ(note, "");
  ASSERT_TRUE(fs::exists(state));
  const std::string s1 = Slurp(state);
  // The second plan on the same snapshot values sees a different row (the first snapshot
  // and the first action), which the synthetic policy's mean over the row shows.
  const double second = plan_at(kT0 + 60.0, 6.0, &note);
  EXPECT_EQ(note, "");
  EXPECT_NE(Slurp(state), s1);
  EXPECT_NE(second, first);
  // Without the state file the second plan is the first one again.
  const std::string kept = Slurp(state);
  fs::remove(state);
  EXPECT_EQ(plan_at(kT0 + 60.0, 6.0, &note), first);
  {
    std::ofstream f(state, std::ios::trunc);
    f << kept;
  }
  // After a gap longer than the staleness: reinitialised, with a warning, the same as a
  // fresh memory.
  const double after_gap = plan_at(kT0 + 120.0 + opts.max_snapshot_age_s + 60.0, 6.0, &note);
  EXPECT_NE(note.find("reinitialised"), std::string::npos) << note;
  EXPECT_EQ(after_gap, first);
  // A corrupt state file is refused, naming it.
  {
    std::ofstream f(state, std::ios::trunc);
    f << "not a state\n";
  }
  try {
    plan_at(kT0 + 1000.0, 6.0, &note);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--memory-state"), std::string::npos);
  }
  fs::remove(state);
}

}  // namespace
}  // namespace vsl::planner
