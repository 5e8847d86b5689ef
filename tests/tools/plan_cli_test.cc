// End-to-end tests of `vsl plan` through the built binary (VSL_BINARY): exit codes,
// messages naming file/row/column, the CIRCLES JSON, atomic replacement, service mode.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/tools/cli_test_util.h"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr double kT0 = 1700000000.0;

using vsl::testing::Slurp;

void Spit(const std::string& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f << text;
}

std::string Config() { return std::string(VSL_SOURCE_DIR) + "/configs/planner.toml"; }

// Segment speeds every 500 m; queue (6 m/s) on [8000, 9000] -> standing frontier at 9000.
std::string Snapshot(double t, double q0 = 8000, double q1 = 9000) {
  std::ostringstream os;
  os.precision(12);
  for (double x = 250.0; x < 15000.0; x += 500.0)
    os << t << "," << x << "," << (x >= q0 && x <= q1 ? 6.0 : 28.0) << "\n";
  return os.str();
}
const char kHeader[] = "time_s,position_m,speed_mps\n";

struct Result {
  int code;
  std::string err;
};

class PlanCliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(::testing::TempDir() + "/plan_cli_" + std::to_string(::getpid()));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const std::string cmd =
        std::string(VSL_BINARY) + " plan --write-demo-policy " + *dir_ + "/policy.pt";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string P(const std::string& name) { return *dir_ + "/" + name; }

  static Result Run(const std::string& args) {
    const std::string err = P("stderr.txt");
    const std::string cmd = std::string(VSL_BINARY) + " plan " + args + " 2> " + err;
    const int st = std::system(cmd.c_str());
    return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, Slurp(err)};
  }
  // One-shot plan of tse (a file) with the demo policy at now = kT0 + 150.
  static Result Plan(const std::string& tse, const std::string& extra = "") {
    std::ostringstream now;
    now.precision(12);
    now << kT0 + 150;
    return Run("--policy " + P("policy.pt") + " --config " + Config() + " --tse " + tse +
               " --out " + P("speed_planner.json") + " --now " + now.str() + " " + extra);
  }
  static std::string* dir_;
};
std::string* PlanCliTest::dir_ = nullptr;

TEST_F(PlanCliTest, StandingBottleneckPlanInCirclesFormat) {
  Spit(P("tse.csv"), kHeader + Snapshot(kT0) + Snapshot(kT0 + 60) + Snapshot(kT0 + 120));
  const Result r = Plan(P("tse.csv"), "--out-profile " + P("profile.h5"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("standing bottleneck at 9000.0 m"));
  EXPECT_THAT(r.err, HasSubstr("latency_ms="));
  const nlohmann::json j = nlohmann::json::parse(Slurp(P("speed_planner.json")));
  ASSERT_EQ(j.size(), 3u * 151u);
  int prev_lane = 0;
  double prev_x = -1.0;
  bool slowed = false;
  for (const auto& rec : j) {
    ASSERT_EQ(rec.size(), 5u);
    for (const char* k : {"position", "lane_num", "target_speed", "max_headway", "published_at"})
      ASSERT_TRUE(rec.at(k).is_string()) << k;
    EXPECT_EQ(rec["published_at"], "1700000150.0");
    const int lane = std::stoi(rec["lane_num"].get<std::string>());
    const double x = std::stod(rec["position"].get<std::string>());
    if (lane == prev_lane) {
      EXPECT_GT(x, prev_x);
    }
    EXPECT_GE(lane, prev_lane);
    prev_lane = lane;
    prev_x = x;
    if (x < 9000.0 && x > 5000.0 && std::stod(rec["target_speed"].get<std::string>()) < 20.0 &&
        rec["max_headway"] != "0")
      slowed = true;
  }
  EXPECT_TRUE(slowed);
  EXPECT_TRUE(fs::exists(P("profile.h5")));
}

TEST_F(PlanCliTest, PreventiveModeMetersUpstreamOfTheBottleneck) {
  Spit(P("tse.csv"), kHeader + Snapshot(kT0) + Snapshot(kT0 + 60) + Snapshot(kT0 + 120));
  const Result r = Plan(P("tse.csv"),
                        "--set buffer.mode='\"preventive\"' "
                        "--set buffer.metered_capacity_veh_per_s=1.6");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("standing bottleneck at 9000.0 m"));
  // The queue (6 m/s = 0.32 veh/m on the FD) is far above the metered density: a stretch
  // of at least u_b * hold_time_s (clamped to l_max = 3000 m) upstream of x_bn = 9000 m.
  const nlohmann::json j = nlohmann::json::parse(Slurp(P("speed_planner.json")));
  int in_stretch = 0;
  for (const auto& rec : j) {
    const double x = std::stod(rec["position"].get<std::string>());
    if (x >= 6100.0 && x <= 8900.0 && rec["max_headway"] == "2") ++in_stretch;
  }
  EXPECT_EQ(in_stretch, 3 * 29) << r.err;
  // Without the bottleneck's capacity the preventive mode is bad input, naming the key.
  const Result bad = Plan(P("tse.csv"), "--set buffer.mode='\"preventive\"'");
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.err, HasSubstr("buffer.metered_capacity_veh_per_s"));
}

TEST_F(PlanCliTest, BadInputExitsTwoNamingTheCellAndKeepsThePreviousPlan) {
  Spit(P("good.csv"), kHeader + Snapshot(kT0 + 120));
  ASSERT_EQ(Plan(P("good.csv")).code, 0);
  const std::string before = Slurp(P("speed_planner.json"));
  const std::string ok = std::to_string(static_cast<long>(kT0 + 120)) + ",250,20\n";
  struct Case {
    std::string text, want;
  } cases[] = {
      {kHeader + ok + std::to_string(static_cast<long>(kT0 + 120)) + ",750,nan\n",
       "bad.csv:3: row 2, column 'speed_mps': value nan is not finite"},
      {kHeader + ok + std::to_string(static_cast<long>(kT0 + 120)) + ",750,-2\n",
       "row 2, column 'speed_mps': speed -2 m/s is negative"},
      {kHeader + ok + std::to_string(static_cast<long>(kT0 + 120)) + ",750,90\n",
       "row 2, column 'speed_mps': speed 90 m/s exceeds planner.max_speed_mps"},
      {kHeader + ok + std::to_string(static_cast<long>(kT0 + 120)) + ",100,20\n",
       "row 2, column 'position_m': unsorted position 100"},
      {kHeader + ok + ok, "row 2, column 'position_m': duplicate position 250"},
      {"", "bad.csv: empty file"},
      {"time,position_m,speed_mps\n" + ok, "bad.csv:1: header: unknown column 'time'"},
      {kHeader + ok + std::to_string(static_cast<long>(kT0 + 120)) + ",750,fast\n",
       "row 2, column 'speed_mps': not a number: 'fast'"},
      {kHeader + Snapshot(kT0 - 1000), "bad.csv:2: row 1: column 'time_s': stale TSE"},
  };
  for (const Case& c : cases) {
    Spit(P("bad.csv"), c.text);
    const Result r = Plan(P("bad.csv"));
    EXPECT_EQ(r.code, 2) << c.want << "\n" << r.err;
    EXPECT_THAT(r.err, HasSubstr(c.want));
    EXPECT_EQ(Slurp(P("speed_planner.json")), before) << c.want;
  }
  // Bad pings and bad policies too.
  Spit(P("pings.csv"), "vehicle_id,time_s,position_m,lane,speed_mps\nav1,1,2,x,4\n");
  Result r = Plan(P("good.csv"), "--pings " + P("pings.csv"));
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("pings.csv:2: row 1, column 'lane'"));
  Spit(P("garbage.pt"), "not torchscript");
  r = Run("--policy " + P("garbage.pt") + " --config " + Config() + " --tse " + P("good.csv") +
          " --out " + P("speed_planner.json"));
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("garbage.pt"));
  // Unknown config key (via --set): exit 2 naming the key.
  r = Plan(P("good.csv"), "--set planner.bogus_m=1");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("planner.bogus_m"));
  EXPECT_EQ(Slurp(P("speed_planner.json")), before);
}

TEST_F(PlanCliTest, FusionUsesPingsOfTheLastInterval) {
  Spit(P("free.csv"), kHeader + Snapshot(kT0 + 120, 0, 0));
  std::ostringstream pings;
  pings.precision(12);
  pings << "vehicle_id,time_s,position_m,lane,speed_mps\n";
  for (int k = 0; k < 30; ++k)
    pings << "av1," << kT0 + 150 - 2 * (29 - k) << "," << 3000 + 10 * k << ",2,12\n";
  Spit(P("pings.csv"), pings.str());
  const Result r =
      Plan(P("free.csv"), "--pings " + P("pings.csv") + " --out-profile " + P("profile.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("pings: 30 used (1 vehicles)"));
  const std::string prof = Slurp(P("profile.csv"));
  EXPECT_THAT(prof, HasSubstr("\n2,3100,28,12,"));  // lane 2 fused at 3100 m
  EXPECT_THAT(prof, HasSubstr("\n1,3100,28,28,"));  // lane 1 untouched
}

TEST_F(PlanCliTest, ServiceSurvivesABadSnapshotAndKeepsHistory) {
  const std::string watch = P("watch");
  fs::create_directories(watch);
  Spit(watch + "/a1.csv", kHeader + Snapshot(kT0));
  Spit(watch + "/a2.csv", kHeader + Snapshot(kT0 + 60));
  Spit(watch + "/a3_bad.csv", kHeader + std::to_string(static_cast<long>(kT0 + 90)) + ",x,1\n");
  Spit(watch + "/a4.csv", kHeader + Snapshot(kT0 + 120));
  Spit(watch + "/.hidden.csv", "junk");
  // Same mtime for all: processed in name order.
  const auto t = fs::last_write_time(watch + "/a1.csv");
  for (const char* n : {"/a2.csv", "/a3_bad.csv", "/a4.csv"}) fs::last_write_time(watch + n, t);
  const Result r = Run("--policy " + P("policy.pt") + " --config " + Config() + " --watch " +
                       watch + " --out " + P("svc.json") + " --now 1700000150 --once");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("skipped a3_bad.csv (last good plan kept)"));
  EXPECT_THAT(r.err, HasSubstr("a4.csv: planned tse_time_s=1700000120.0 lanes=3 standing=3"));
  EXPECT_THAT(r.err, HasSubstr("stopped after 3 plans (1 files skipped)"));
  EXPECT_THAT(r.err, ::testing::Not(HasSubstr("hidden")));
  EXPECT_TRUE(fs::exists(P("svc.json")));
}

// `vsl plan --controller mpc`: no policy, the same CIRCLES JSON, the solve status logged.
TEST_F(PlanCliTest, MpcPlannerNeedsNoPolicyAndWritesTheCirclesJson) {
  Spit(P("mpc_tse.csv"), kHeader + Snapshot(kT0) + Snapshot(kT0 + 60) + Snapshot(kT0 + 120));
  const std::string out = P("mpc.json");
  fs::remove(out);
  Result r = Run("--controller mpc --config " + Config() + " --tse " + P("mpc_tse.csv") +
                 " --out " + out + " --now 1700000150 --out-profile " + P("mpc_profile.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("vsl plan: planner mpc (Ipopt QP): d_max 300 m"));
  EXPECT_THAT(r.err, HasSubstr("vsl plan: lane 1: mpc solved: ipopt Solve_Succeeded"));
  EXPECT_THAT(r.err, HasSubstr("vsl plan: lane 2: mpc plan of lane 1 (same smoothed profile)"));
  const nlohmann::json j = nlohmann::json::parse(Slurp(out));
  ASSERT_EQ(j.size(), 3u * 151u);
  double slowest = 1e9;
  for (const auto& rec : j) {
    ASSERT_EQ(rec.size(), 5u);
    EXPECT_EQ(rec["published_at"], "1700000150.0");
    EXPECT_EQ(rec["max_headway"], "0");  // gap_elsewhere: the MPC designs no buffer
    slowest = std::min(slowest, std::stod(rec["target_speed"].get<std::string>()));
  }
  EXPECT_LT(slowest, 12.0);  // it slows down for the queue on [8000, 9000]
  EXPECT_THAT(Slurp(P("mpc_profile.csv")),
              HasSubstr("# lane 1 mpc: status=solved ipopt_status=Solve_Succeeded"));
  // Service mode shares the code path.
  const std::string watch = P("watch_mpc");
  fs::create_directories(watch);
  Spit(watch + "/m1.csv", kHeader + Snapshot(kT0 + 120));
  r = Run("--controller mpc --config " + Config() + " --watch " + watch + " --out " +
          P("mpc_svc.json") + " --now 1700000150 --once");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("m1.csv: planned tse_time_s=1700000120.0 lanes=3 standing=0 "
                               "sites=0 pings=0 mpc=solved,solved,solved"));
  // An infeasible [mpc] setting still writes a plan (the smoothed profile) and says why.
  r = Run("--controller mpc --config " + Config() + " --tse " + P("mpc_tse.csv") + " --out " + out +
          " --now 1700000150 --set mpc.v_max_mps=20");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("lane 1: mpc fallback to the smoothed profile: infeasible: even "
                               "at mpc.v_max_mps = 20"));
}

TEST_F(PlanCliTest, MpcBadConfigValueExitsTwoNamingTheKeyAndWritesNothing) {
  Spit(P("mpc_good.csv"), kHeader + Snapshot(kT0 + 120));
  std::string text = Slurp(Config());
  const std::string key = "d_max_m = 300.0";
  const std::size_t at = text.find(key);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, key.size(), "d_max_m = -5.0");
  const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
  Spit(P("bad_mpc.toml"), text);
  const std::string out = P("mpc_none.json");
  fs::remove(out);
  auto run = [&](const std::string& config, const std::string& extra) {
    return Run("--controller mpc --config " + config + " --tse " + P("mpc_good.csv") + " --out " +
               out + " --now 1700000150 " + extra);
  };
  Result r = run(P("bad_mpc.toml"), "");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_THAT(r.err, HasSubstr("bad_mpc.toml:" + std::to_string(line) +
                               ": key 'mpc.d_max_m': must be finite and > 0, got -5"));
  EXPECT_FALSE(fs::exists(out));
  r = run(Config(), "--set mpc.time_step_s=0");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_THAT(r.err, HasSubstr("--set: key 'mpc.time_step_s': must be finite and > 0, got 0"));
  r = run(Config(), "--set mpc.d_max=5");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_THAT(r.err, HasSubstr("key 'mpc.d_max': unknown key"));
  EXPECT_FALSE(fs::exists(out));
  // The rl planner validates [mpc] too, and --policy stays required there.
  r = Run("--config " + P("bad_mpc.toml") + " --tse " + P("mpc_good.csv") + " --out " + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("--policy is required"));
  r = Run("--controller qp --config " + Config() + " --tse " + P("mpc_good.csv") + " --out " + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("--controller: unknown controller 'qp'"));
  r = Run("--controller none --config " + Config() + " --tse " + P("mpc_good.csv") + " --out " +
          out);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("--controller none"));
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(PlanCliTest, ServiceStopsCleanlyOnSigterm) {
  const std::string watch = P("watch_sig");
  fs::create_directories(watch);
  const std::string out = P("sig.json");
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string policy = P("policy.pt"), cfg = Config(), log = P("sig_log.txt");
    FILE* f = std::freopen(log.c_str(), "w", stderr);
    (void)f;
    ::execl(VSL_BINARY, VSL_BINARY, "plan", "--policy", policy.c_str(), "--config", cfg.c_str(),
            "--watch", watch.c_str(), "--out", out.c_str(), "--poll-s", "0.05", "--set",
            "planner.max_snapshot_age_s=0", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Drop a snapshot in once the service runs (written elsewhere, renamed in).
  Spit(P("incoming.csv"), kHeader + Snapshot(kT0));
  fs::rename(P("incoming.csv"), watch + "/s1.csv");
  for (int i = 0; i < 600 && !fs::exists(out); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_TRUE(fs::exists(out));
  ::kill(pid, SIGTERM);
  int st = 0;
  ASSERT_EQ(::waitpid(pid, &st, 0), pid);
  ASSERT_TRUE(WIFEXITED(st)) << "killed by a signal";
  EXPECT_EQ(WEXITSTATUS(st), 0);
  EXPECT_THAT(Slurp(P("sig_log.txt")), HasSubstr("stopped after 1 plans"));
}

}  // namespace
