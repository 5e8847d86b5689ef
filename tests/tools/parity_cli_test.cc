// Train what you deploy, through the binary: the env's control step (configs/default.toml)
// and `vsl plan` (configs/planner_default.toml, the shipped twin) on the same TSE snapshot
// and pings give bit-identical targets and headways; and `vsl plan` lays a buffer at a known
// bottleneck before any queue exists, querying the policy.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "envs/env_factory.h"
#include "envs/traffic_env.h"
#include "src/io/config.h"
#include "src/io/hdf5_io.h"
#include "tests/tools/cli_test_util.h"

namespace vsl {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::RunVsl;

std::string Src(const std::string& rel) { return std::string(VSL_SOURCE_DIR) + "/" + rel; }

std::string Exact(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

class ParityCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/parity_cli_" + std::to_string(::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& n) const { return dir_ + "/" + n; }
  std::string dir_;
};

envs::EnvConfig DefaultEnv(const std::vector<std::string>& sets) {
  io::Config c = io::Config::LoadFile(Src("configs/default.toml"), sets);
  envs::EnvConfig e = envs::ParseEnvConfig(c.root());
  return e;
}

void WriteInputs(const envs::TrafficVecEnv& env, const std::string& tse, const std::string& pings) {
  std::ofstream t(tse);
  t << "time_s,position_m,speed_mps\n";
  const control::TseSnapshot& s = env.last_snapshot(0);
  for (size_t j = 0; j < s.position_m.size(); ++j)
    t << Exact(s.time_s) << "," << Exact(s.position_m[j]) << "," << Exact(s.speed_mps[j]) << "\n";
  std::ofstream p(pings);
  p << "vehicle_id,time_s,position_m,lane,speed_mps\n";
  for (size_t k = 0; k < env.last_pings(0).size(); ++k) {
    const control::Ping& g = env.last_pings(0)[k];
    p << env.last_ping_ids(0)[k] << "," << Exact(g.time_s) << "," << Exact(g.position_m) << ","
      << g.lane << "," << Exact(g.speed_mps) << "\n";
  }
}

TEST_F(ParityCli, EnvControlStepEqualsVslPlanBitForBit) {
  // Identification off on both sides: `vsl plan` one-shot sees no earlier updates, so only
  // the known site may design (the library test covers the tracker history).
  const std::vector<std::string> sets = {"bottleneck.identify=false"};
  envs::TrafficVecEnv env(DefaultEnv(sets), 1, 1);
  env.SetAutoreset(false);
  std::vector<float> obs;
  env.Reset(5, &obs);
  envs::StepResult step;
  int compared = 0;
  for (int k = 0; k < 45 && compared < 3; ++k) {
    const float action = 0.15f + 0.01f * static_cast<float>(k % 16);
    WriteInputs(env, P("tse.csv"), P("pings.csv"));
    const double now = env.road_data(0).t;
    env.Step({action}, &step);
    if (!env.last_design(0).has_buffer()) continue;
    const testing::Result r =
        RunVsl({"plan", "--controller", "constant:" + Exact(static_cast<double>(action)),
                "--config", Src("configs/planner_default.toml"), "--set",
                "bottleneck.identify=false", "--tse", P("tse.csv"), "--pings", P("pings.csv"),
                "--now", Exact(now), "--out", P("plan.json"), "--out-profile", P("profile.h5")});
    ASSERT_EQ(r.code, 0) << r.output;
    const io::H5File f = io::H5File::Open(P("profile.h5"));
    const std::vector<double> target = f.ReadDataset("/lane_1/target_speed_mps").data;
    const std::vector<double> gap = f.ReadDataset("/lane_1/max_headway").data;
    ASSERT_EQ(target, env.applied_target(0)) << "step " << k;
    ASSERT_EQ(gap.size(), env.applied_headway(0).size());
    for (size_t i = 0; i < gap.size(); ++i) ASSERT_EQ(gap[i], env.applied_headway(0)[i]);
    ++compared;
  }
  EXPECT_EQ(compared, 3) << "too few steps with a buffer to compare";
}

// A rising approach density (0.09 veh/m over four lanes, 21.6 m/s) and no queue.
void WriteRising(const std::string& path) {
  std::ofstream t(path);
  t << "time_s,position_m,speed_mps\n";
  for (double x = 200.0; x < 10000.0; x += 400.0) t << "1700000000," << x << ",21.5625\n";
}

TEST_F(ParityCli, PlanActsAtAKnownBottleneckBeforeBreakdown) {
  WriteRising(P("rising.csv"));
  ASSERT_EQ(RunVsl({"plan", "--write-demo-policy", P("demo.pt")}).code, 0);
  const testing::Result r =
      RunVsl({"plan", "--policy", P("demo.pt"), "--config", Src("configs/planner_default.toml"),
              "--tse", P("rising.csv"), "--now", "1700000060", "--out", P("plan.json"),
              "--out-profile", P("profile.csv")});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("policy_queries=1"));
  EXPECT_THAT(r.output, HasSubstr("lane 1: known bottleneck at 8600.0 m"));
  const std::string prof = testing::Slurp(P("profile.csv"));
  EXPECT_THAT(prof, HasSubstr("standing_bottleneck_m=none"));
  EXPECT_THAT(prof, HasSubstr("site: x_m=8600 known=1"));
  EXPECT_THAT(prof, ::testing::AnyOf(HasSubstr("design_status=converged"),
                                     HasSubstr("design_status=clamped_to_max")));
  // Identification only (today's planner): the same snapshot, no site, no query.
  const testing::Result id =
      RunVsl({"plan", "--policy", P("demo.pt"), "--config", Src("configs/planner_default.toml"),
              "--set", "bottleneck.known_m=[]", "--tse", P("rising.csv"), "--now", "1700000060",
              "--out", P("plan2.json")});
  ASSERT_EQ(id.code, 0) << id.output;
  EXPECT_THAT(id.output, HasSubstr("policy_queries=0"));
}

// Issue 26: `vsl plan` with the guard on lays the buffer of the same snapshot where the site's
// bound is positive and none where it is negative, and says so in the profile and the log.
TEST_F(ParityCli, PlanGuardOpensAndClosesAndSaysSo) {
  WriteRising(P("rising.csv"));
  ASSERT_EQ(RunVsl({"plan", "--write-demo-policy", P("demo.pt")}).code, 0);
  // q_best = 0.95 x 1.69 = 1.6055 veh/s: q_drop 1.5 opens the guard, 1.65 closes it.
  for (const char* q_drop : {"1.5", "1.65"}) {
    const bool open = std::string(q_drop) == "1.5";
    const testing::Result r = RunVsl(
        {"plan", "--policy", P("demo.pt"), "--config", Src("configs/planner_default.toml"), "--set",
         "guard.enabled=true", "--set",
         std::string("analysis.dropped_discharge_veh_per_s=") + q_drop, "--tse", P("rising.csv"),
         "--now", "1700000060", "--out", P("plan.json"), "--out-profile", P("profile.csv")});
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_THAT(r.output, HasSubstr("policy_queries=1"));
    const std::string prof = testing::Slurp(P("profile.csv"));
    EXPECT_THAT(prof, HasSubstr(std::string("policy_queried=1 guard_open=") + (open ? "1" : "0")));
    EXPECT_THAT(prof, HasSubstr(std::string("known=1 rho_b_veh_per_m=")));
    if (open) {
      EXPECT_THAT(r.output, HasSubstr("guard_open=1"));
      EXPECT_THAT(prof, ::testing::AnyOf(HasSubstr("design_status=converged"),
                                         HasSubstr("design_status=clamped_to_max")));
    } else {
      EXPECT_THAT(r.output, HasSubstr("guard_open=0"));
      EXPECT_THAT(prof, HasSubstr("design_status=guard_closed"));
    }
  }
  // Bad guard input: exit 2 naming the key, no output written.
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"guard.enabled=true"},
        std::vector<std::string>{"guard.enabled=true", "analysis.dropped_discharge_veh_per_s=9"},
        std::vector<std::string>{"guard.enabled=2"}}) {
    std::vector<std::string> args = {"plan",
                                     "--policy",
                                     P("demo.pt"),
                                     "--config",
                                     Src("configs/planner_default.toml"),
                                     "--tse",
                                     P("rising.csv"),
                                     "--now",
                                     "1700000060",
                                     "--out",
                                     P("bad.json")};
    for (const std::string& b : bad) {
      args.push_back("--set");
      args.push_back(b);
    }
    const testing::Result r = RunVsl(args);
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_THAT(r.output, ::testing::AnyOf(HasSubstr("guard.enabled"), HasSubstr("[analysis]"),
                                           HasSubstr("analysis.dropped_discharge_veh_per_s")));
    EXPECT_FALSE(fs::exists(P("bad.json")));
  }
}

// Issue 26 through the binary: an action in the "off" band in the env and `vsl plan
// --controller constant:off` give the same target (the smoothed TSE), and a closed guard in
// the env (a 20% release margin) and in `vsl plan` ([guard] enabled with the site's dropped
// discharge) too, bit for bit; the plan's profile shows the guard's decision.
TEST_F(ParityCli, OffAndTheGuardEqualVslPlanBitForBit) {
  const std::vector<std::string> sets = {"bottleneck.identify=false",
                                         "action.off_band_veh_per_m=0.02"};
  for (const bool closed : {false, true}) {
    std::vector<std::string> env_sets = sets;
    if (closed) env_sets.push_back("buffer.release_margin=0.2");
    const envs::EnvConfig cfg = DefaultEnv(env_sets);
    envs::TrafficVecEnv env(cfg, 1, 1);
    env.SetAutoreset(false);
    std::vector<float> obs;
    env.Reset(5, &obs);
    envs::StepResult step;
    const double q_drop = cfg.SiteInput().dropped_discharge_veh_per_s;
    int compared = 0;
    for (int k = 0; k < 30 && compared < 2; ++k) {
      WriteInputs(env, P("tse.csv"), P("pings.csv"));
      const double now = env.road_data(0).t;
      env.Step({closed ? 0.26f : 0.32f}, &step);
      if (k < 20) continue;  // a loaded approach, where a buffer would be laid
      std::vector<std::string> args = {"plan",
                                       "--config",
                                       Src("configs/planner_default.toml"),
                                       "--set",
                                       "bottleneck.identify=false",
                                       "--tse",
                                       P("tse.csv"),
                                       "--pings",
                                       P("pings.csv"),
                                       "--now",
                                       Exact(now),
                                       "--out",
                                       P("plan.json"),
                                       "--out-profile",
                                       P("profile.h5")};
      if (closed) {
        EXPECT_EQ(env.last_design(0).status, design::DesignStatus::kGuardClosed);
        EXPECT_FALSE(step.info[0].guard_open);
        for (const std::string& a :
             {std::string("--controller"), std::string("constant:0.26"), std::string("--set"),
              std::string("buffer.release_margin=0.2"), std::string("--set"),
              std::string("guard.enabled=true"), std::string("--set"),
              "analysis.dropped_discharge_veh_per_s=" + Exact(q_drop)})
          args.push_back(a);
      } else {
        EXPECT_EQ(env.last_design(0).status, design::DesignStatus::kOff);
        args.push_back("--controller");
        args.push_back("constant:off");
      }
      const testing::Result r = RunVsl(args);
      ASSERT_EQ(r.code, 0) << r.output;
      const io::H5File f = io::H5File::Open(P("profile.h5"));
      const std::vector<double> target = f.ReadDataset("/lane_1/target_speed_mps").data;
      EXPECT_EQ(target, env.applied_target(0)) << "step " << k;
      EXPECT_EQ(target, f.ReadDataset("/lane_1/smoothed_mps").data);  // the smoothed TSE
      if (closed) {
        EXPECT_EQ(f.ReadStringAttr("/lane_1", "design_status"), "guard_closed");
        EXPECT_EQ(f.ReadDoubleAttr("/lane_1", "guard_open"), 0.0);
        EXPECT_LT(f.ReadDoubleAttr("/lane_1", "guard_rate_gain_veh_per_s"), 0.0);
        EXPECT_THAT(r.output, HasSubstr("guard_closed"));
        EXPECT_THAT(r.output, HasSubstr("guard_open=0"));
      } else {
        EXPECT_EQ(f.ReadStringAttr("/lane_1", "design_status"), "off");
        EXPECT_THAT(r.output, ::testing::Not(HasSubstr("guard_open")));
      }
      ++compared;
    }
    EXPECT_EQ(compared, 2);
  }
}

// The new token's bad spellings exit 2 naming the token, before any output is written.
TEST_F(ParityCli, BadOffTokensExitTwoAndWriteNothing) {
  for (const char* bad : {"constant:of", "constant:off:1"}) {
    const testing::Result r =
        RunVsl({"plan", "--controller", bad, "--config", Src("configs/planner_default.toml"),
                "--tse", P("none.csv"), "--out", P("plan.json")});
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_THAT(r.output, HasSubstr(std::string("'") + bad + "'"));
    EXPECT_FALSE(fs::exists(P("plan.json")));
  }
  // constant:off in the env needs the "off" band of the action range.
  const testing::Result e =
      RunVsl({"evaluate", "--config", Src("configs/default.toml"), "--baseline", "constant:off",
              "--episodes", "1", "--out", P("eval.h5")});
  EXPECT_EQ(e.code, 2) << e.output;
  EXPECT_THAT(e.output, HasSubstr("constant:off"));
  EXPECT_THAT(e.output, HasSubstr("action.off_band_veh_per_m"));
  EXPECT_FALSE(fs::exists(P("eval.h5")));
}

}  // namespace
}  // namespace vsl
