// End-to-end tests of `vsl microsim` through the built binary (VSL_BINARY): bad input
// exits 2 naming the problem with no output written; short SUMO runs (a 3 km corridor,
// 10 simulated minutes) write the HDF5 record, the figures and the machine-readable line.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "src/io/config.h"
#include "src/io/hdf5_io.h"
#include "tests/tools/cli_test_util.h"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using vsl::testing::Result;
using vsl::testing::RunVsl;

const std::string kConfig = std::string(VSL_SOURCE_DIR) + "/configs/microsim.toml";

// A short corridor: 3 km, zone [2000, 2600], 10 minutes; the planner sees all of it.
const std::vector<std::string> kShort = {"--set", "corridor.length_m=3000",
                                         "--set", "zone.start_m=2000",
                                         "--set", "zone.end_m=2600",
                                         "--set", "planner.end_m=3000",
                                         "--set", "sim.duration_s=600",
                                         "--set", "demand.av_share=0.1",
                                         "--set", "bottleneck.known_m=[2000.0]"};

class MicrosimCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string t = ::testing::TempDir() + "/vsl_microsim_cli_XXXXXX";
    ASSERT_NE(::mkdtemp(t.data()), nullptr);
    dir_ = t;
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& n) const { return dir_ + "/" + n; }
  bool Empty() const { return fs::is_empty(dir_); }
  Result Run(std::vector<std::string> args, bool shorten = true) {
    std::vector<std::string> a = {"microsim", "--config", kConfig};
    if (shorten) a.insert(a.end(), kShort.begin(), kShort.end());
    a.insert(a.end(), args.begin(), args.end());
    return RunVsl(a);
  }
  std::string dir_;
};

TEST_F(MicrosimCliTest, UnknownControllerExits2) {
  const Result r = Run({"--controller", "magic", "--out", P("m.h5")});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("unknown controller 'magic'"));
  EXPECT_TRUE(Empty());
  const Result c = Run({"--controller", "constant:-1", "--out", P("m.h5")});
  EXPECT_EQ(c.code, 2) << c.output;
  EXPECT_THAT(c.output, HasSubstr("rho_b"));
  EXPECT_TRUE(Empty());
  // The registry's names only ("planner" was the old spelling of "policy").
  const Result p = Run({"--controller", "planner", "--out", P("m.h5")});
  EXPECT_EQ(p.code, 2) << p.output;
  EXPECT_THAT(p.output, HasSubstr("unknown controller 'planner'"));
  // A constant outside [action] is refused, naming the bounds; so is a repeat.
  const Result b = Run({"--controller", "constant:0.5", "--out", P("m.h5")});
  EXPECT_EQ(b.code, 2) << b.output;
  EXPECT_THAT(b.output, HasSubstr("outside the action bounds [0.0654, 0.0819]"));
  const Result d = Run({"--controller", "none", "--controller", "none", "--out", P("m.h5")});
  EXPECT_EQ(d.code, 2) << d.output;
  EXPECT_THAT(d.output, HasSubstr("given twice"));
  EXPECT_TRUE(Empty());
}

TEST_F(MicrosimCliTest, MissingPolicyExits2) {
  const Result r = Run({"--controller", "policy", "--policy", P("nope.pt"), "--out", P("m.h5")});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("nope.pt"));
  EXPECT_TRUE(Empty());
  const Result n = Run({"--controller", "policy", "--set", "policy.path=\"\"", "--out", P("m.h5")});
  EXPECT_EQ(n.code, 2) << n.output;
  EXPECT_THAT(n.output, HasSubstr("--policy is required"));
  EXPECT_TRUE(Empty());
  // Without --policy the config's [policy] path (issue 26), checked before anything runs.
  const Result c = Run({"--controller", "policy", "--set", "policy.path=\"" + P("gone.pt") + "\"",
                        "--out", P("m.h5")});
  EXPECT_EQ(c.code, 2) << c.output;
  EXPECT_THAT(c.output, HasSubstr("key 'policy.path'"));
  EXPECT_TRUE(Empty());
}

TEST_F(MicrosimCliTest, BadConfigExits2NamingTheKey) {
  const Result u = Run({"--controller", "none", "--set", "zone.colour=1", "--out", P("m.h5")});
  EXPECT_EQ(u.code, 2) << u.output;
  EXPECT_THAT(u.output, HasSubstr("zone.colour"));
  const Result z = Run({"--controller", "none", "--set", "zone.end_m=1500", "--out", P("m.h5")});
  EXPECT_EQ(z.code, 2) << z.output;
  EXPECT_THAT(z.output, HasSubstr("zone.end_m"));
  const Result l = Run({"--controller", "none", "--set", "planner.lanes=2", "--set",
                        "planner.lane_nums=[1,2]", "--out", P("m.h5")});
  EXPECT_EQ(l.code, 2) << l.output;
  EXPECT_THAT(l.output, HasSubstr("planner.lanes"));
  const Result s =
      Run({"--controller", "none", "--set", "observation.latency_s=600", "--out", P("m.h5")});
  EXPECT_EQ(s.code, 2) << s.output;
  EXPECT_THAT(s.output, HasSubstr("observation.latency_s"));
  const Result o = Run({"--controller", "none", "--out", P("no/such/dir/m.h5")});
  EXPECT_EQ(o.code, 2) << o.output;
  EXPECT_THAT(o.output, HasSubstr("--out"));
  EXPECT_TRUE(Empty());
}

TEST_F(MicrosimCliTest, GapOpenerRunsTheClosedLoopSafely) {
  // The gap opener over the FollowerStopper with the buffer off (the smoothed TSE as the
  // target): the AVs are driven (control calls), nobody collides or brakes at SUMO's
  // emergency level, and the record says which controller drove.
  const Result r = Run({"--controller", "constant:off", "--set", "av_controller.mode=gap_opener",
                        "--seed", "2", "--no-figures", "--out", P("g.h5")});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr(" collisions=0 "));
  EXPECT_THAT(r.output, HasSubstr(" emergency_braking_severe=0 "));
  // The mode is wired: the FollowerStopper alone drives the same seed differently.
  const Result fs =
      Run({"--controller", "constant:off", "--set", "av_controller.mode=follower_stopper", "--seed",
           "2", "--no-figures", "--out", P("f.h5")});
  ASSERT_EQ(fs.code, 0) << fs.output;
  const auto metrics_line = [](const std::string& out) {
    const std::size_t a = out.find("controller=constant:off throughput");
    return a == std::string::npos ? std::string() : out.substr(a, out.find('\n', a) - a);
  };
  ASSERT_FALSE(metrics_line(r.output).empty());
  EXPECT_NE(metrics_line(r.output), metrics_line(fs.output));
}

TEST_F(MicrosimCliTest, ShortConstantRunWritesRecordFiguresAndLine) {
  const Result r = Run({"--controller", "constant:0.072", "--seed", "3", "--out", P("m.h5")});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("controller=constant:0.072 throughput_veh_per_h="));
  EXPECT_THAT(r.output, HasSubstr(" speed_std_mph="));
  EXPECT_THAT(r.output, HasSubstr("vehicle_steps_per_s="));
  EXPECT_THAT(r.output, HasSubstr("paper IDM"));
  EXPECT_TRUE(fs::exists(P("m.speed.png")));
  EXPECT_TRUE(fs::exists(P("m.edie.png")));
  EXPECT_TRUE(fs::exists(P("m.target.png")));  // the target at the approach, the buffer
  const vsl::io::H5File f = vsl::io::H5File::Open(P("m.h5"));
  EXPECT_EQ(f.ReadStringAttr("/", "controller"), "constant:0.072");
  const auto limit = f.ReadDataset("/zone/speed_limit_mps");
  EXPECT_EQ(limit.dims[0], 1200u);  // every 0.5 s step of 600 s
  const auto tgt = f.ReadDataset("/targets/target_mps");
  ASSERT_EQ(tgt.dims.size(), 2u);
  EXPECT_EQ(tgt.dims[0], 7u);   // plans at 240, 300, ..., 600 s (180 s latency)
  EXPECT_EQ(tgt.dims[1], 31u);  // 0, 100, ..., 3000 m
  const auto k = f.ReadDataset("/edie/density_veh_per_m");
  EXPECT_EQ(k.dims[0], 10u);  // 60 s bins
  EXPECT_EQ(k.dims[1], 30u);  // 100 m cells
  EXPECT_TRUE(f.Exists("/av/position_m"));
  EXPECT_EQ(f.ReadTable("/metrics").rows.size(), 1u);
}

TEST_F(MicrosimCliTest, PaperConfigPrintsThePapersTableWithTheAuthorsThroughput) {
  // configs/microsim_paper.toml, 3 km, 4 simulated minutes (0.1 s steps): the authors' zone
  // law, PFM2019RAV4 fuel, the paper's 1492.4 beside the crossing-interval row.
  const std::string paper = std::string(VSL_SOURCE_DIR) + "/configs/microsim_paper.toml";
  const Result r = RunVsl({"microsim",
                           "--config",
                           paper,
                           "--set",
                           "corridor.length_m=3000",
                           "--set",
                           "zone.start_m=2000",
                           "--set",
                           "zone.end_m=2600",
                           "--set",
                           "planner.end_m=3000",
                           "--set",
                           "sim.duration_s=240",
                           "--set",
                           "output.congested_window_s=[60,240]",
                           "--set",
                           "bottleneck.known_m=[2000.0]",
                           "--controller",
                           "none",
                           "--no-figures",
                           "--out",
                           P("p.h5")});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr(" energy_model=pfm2019rav4"));
  EXPECT_THAT(r.output, ::testing::ContainsRegex("zone end, crossing interval +1492.40 +1567.18"));
  EXPECT_THAT(r.output, ::testing::ContainsRegex("bottleneck throughput \\(veh/h\\) +- +- "));
  EXPECT_THAT(r.output, HasSubstr(" zone_forced_steps="));
  EXPECT_THAT(r.output, HasSubstr("collisions=0 "));
  // The run record keeps the new columns (the multi-seed summary reads them back).
  const vsl::io::H5Table t = vsl::io::H5File::Open(P("p.h5")).ReadTable("/metrics");
  bool interval = false;
  for (std::size_t i = 0; i < t.columns.size(); ++i)
    if (t.columns[i] == "throughput_interval_veh_per_h") interval = t.rows[0][i] > 1000.0;
  EXPECT_TRUE(interval);
}

TEST_F(MicrosimCliTest, SeedsRunInParallelProcessesAndPlannerRuns) {
  // The synthetic policy of `vsl plan` (obs offsets -2000..500 m) fits the 3 km corridor.
  ASSERT_EQ(RunVsl({"plan", "--write-demo-policy", P("policy.pt")}).code, 0);
  const Result r = Run({"--controller", "policy", "--policy", P("policy.pt"), "--seeds", "1,2",
                        "--no-figures", "--out", P("s.h5")});
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"s.h5", "s.policy.s1.h5", "s.policy.s2.h5"})
    EXPECT_TRUE(fs::exists(P(f))) << f;
  EXPECT_THAT(r.output, HasSubstr("controller=policy throughput_veh_per_h="));
  EXPECT_THAT(r.output, HasSubstr("policy (2 seeds)"));
  const vsl::io::H5File f = vsl::io::H5File::Open(P("s.h5"));
  EXPECT_EQ(f.ReadTable("/runs").rows.size(), 2u);
  EXPECT_EQ(f.ReadStringAttr("/", "controllers"), "policy");
  // The known head is a site from the first plan on: the policy is asked every update.
  const vsl::io::H5File one = vsl::io::H5File::Open(P("s.policy.s1.h5"));
  const auto rho = one.ReadDataset("/targets/rho_b_veh_per_m").data;
  ASSERT_FALSE(rho.empty());
  for (double v : rho) EXPECT_FALSE(std::isnan(v));
}

TEST_F(MicrosimCliTest, NewKeysFollowTheBadInputRule) {
  // Vehicle controller, noise model, four-lane geometry, probes: exit 2 naming file/--set,
  // line and key, nothing written.
  const std::pair<std::vector<std::string>, const char*> bad[] = {
      {{"--set", "av_controller.mode=pid"}, "key 'av_controller.mode'"},
      {{"--set", "av_controller.catch_up_speed_mps=-1"}, "key 'av_controller.catch_up_speed_mps'"},
      {{"--set", "av_controller.mode=gap_opener", "--set",
        "av_controller.gap_opener.leader_gain=3"},
       "key 'av_controller.gap_opener.leader_gain'"},
      {{"--set", "av_controller.gap_opener.reference=ahead"},
       "key 'av_controller.gap_opener.reference'"},
      {{"--set", "av_controller.mode=gap_opener", "--set",
        "av_controller.gap_opener.reference_lookahead_m=[0,-5]"},
       "key 'av_controller.gap_opener.reference_lookahead_m'"},
      {{"--set", "human_noise.model=brownian"}, "key 'human_noise.model'"},
      {{"--set", "human_noise.reaction_time_s=9"}, "key 'human_noise.reaction_time_s'"},
      {{"--set", "corridor.lanes=9"}, "key 'corridor.lanes'"},
      {{"--set", "ramps.enabled=true", "--set", "ramps.off_share=2"}, "key 'ramps.off_share'"},
  };
  for (const auto& [set, want] : bad) {
    std::vector<std::string> a = {"--controller", "none", "--out", P("m.h5")};
    a.insert(a.end(), set.begin(), set.end());
    const Result r = Run(a);
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_THAT(r.output, HasSubstr(want));
    EXPECT_THAT(r.output, HasSubstr("--set"));  // where the value came from
    EXPECT_TRUE(Empty());
  }
  // In the file: its name and line.
  const std::string cfg = P("bad.toml");
  {
    std::ofstream f(cfg);
    f << vsl::testing::Slurp(kConfig) << "\n[ramps]\nenabled = true\non_length_m = -3.0\n";
  }
  const Result r =
      RunVsl({"microsim", "--config", cfg, "--controller", "none", "--out", P("m.h5")});
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("bad.toml:"));
  EXPECT_THAT(r.output, HasSubstr("key 'ramps.on_length_m'"));
  EXPECT_FALSE(fs::exists(P("m.h5")));
  // Probes fix the targets: no planner with them.
  const Result p = Run(
      {"--controller", "constant:0.07", "--set", "av.probe_speeds_mps=[5]", "--out", P("m.h5")});
  EXPECT_EQ(p.code, 2) << p.output;
  EXPECT_THAT(p.output, HasSubstr("av.probe_speeds_mps"));
  EXPECT_FALSE(fs::exists(P("m.h5")));
}

TEST_F(MicrosimCliTest, FullDefaultRunHasNoCollisionAndNoEmergencyBraking) {
  // The whole default scenario (11 km, 90 minutes) with the planner's path in the loop
  // (constant:0.0654, u_b at the one-lane release speed) and the FollowerStopper driving the AVs:
  // SUMO reports no collision, an AV brakes harder than its decel only when its failsafe handed it
  // to SUMO's car following, and nobody brakes at the emergency level (SUMO's warning level).
  const Result r =
      // The shipped config's guard and release region are off here: the buffer is laid and
      // the FollowerStopper drives every AV everywhere (issue 26's defaults would hand them
      // to SUMO from 8 km on and close the guard).
      Run({"--controller", "constant:0.0654", "--set", "av_controller.mode=follower_stopper",
           "--set", "av_controller.release_region_m=[]", "--set", "guard.enabled=false",
           "--no-figures", "--quiet", "--out", P("full.h5")},
          /*shorten=*/false);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr(" collisions=0 "));
  EXPECT_THAT(r.output, HasSubstr(" emergency_braking_severe=0 "));
  EXPECT_THAT(r.output, HasSubstr(" emergency_stops=0 "));
  const vsl::io::H5Table t = vsl::io::H5File::Open(P("full.h5")).ReadTable("/metrics");
  auto col = [&](const std::string& n) {
    for (std::size_t i = 0; i < t.columns.size(); ++i)
      if (t.columns[i] == n) return t.rows[0][i];
    ADD_FAILURE() << "no column " << n;
    return -1.0;
  };
  EXPECT_EQ(col("duration_s"), 5400.0);
  EXPECT_EQ(col("collisions"), 0.0);
  EXPECT_EQ(col("collisions_av_collider"), 0.0);
  EXPECT_LE(col("emergency_braking_av"), col("failsafe_steps"));
  EXPECT_EQ(col("emergency_braking_severe"), 0.0);
  EXPECT_GT(col("control_calls"), 1e5);  // a command per AV and step
  EXPECT_GT(col("throughput_congested_veh_per_h"), 0.0);
  EXPECT_GT(col("throughput_up_veh_per_h"), 0.0);
}

TEST_F(MicrosimCliTest, CalibrateFitsARunAndRejectsBadInput) {
  // A short congested run: 3 km, zone [2000, 2600], 8 free minutes at 900 veh/h, then a
  // surge of 2400 veh/h that breaks the zone down.
  const Result m =
      Run({"--controller", "none", "--set", "sim.duration_s=1500", "--set",
           "demand.times_s=[0,480,540]", "--set", "demand.flow_veh_per_h=[900,900,2400]", "--set",
           "demand.av_share=0.04", "--no-figures", "--quiet", "--out", P("run.h5")});
  ASSERT_EQ(m.code, 0) << m.output;
  const Result c = RunVsl({"calibrate", "--microsim", P("run.h5"), "--out", P("fit.toml")});
  ASSERT_EQ(c.code, 0) << c.output;
  const std::string fit = vsl::testing::Slurp(P("fit.toml"));
  for (const char* k : {"[fd]", "gamma_mps = ", "rho_max_veh_per_m = ", "[[road.zone]]",
                        "onset_density_veh_per_m = ", "congested_speed_limit_mps = ",
                        "metered_capacity_veh_per_s = ", "stop-and-go cycles"})
    EXPECT_THAT(fit, HasSubstr(k));
  // The fit is TOML with the config's key names: the config parser reads it back.
  const vsl::io::Config t = vsl::io::Config::LoadFile(P("fit.toml"));
  const double gamma = t.root().GetTable("fd")->GetDouble("gamma_mps");
  EXPECT_GT(gamma, 20.0);
  EXPECT_LT(gamma, 45.0);
  // The zone broke down: the dropped discharge for `vsl analyze`. This run's free phase is
  // demand-limited (900 veh/h), so its "capacity" is the demand's and lies below the drop:
  // the fit says so.
  const double q_cap = t.root().GetTable("buffer")->GetDouble("metered_capacity_veh_per_s");
  const double q_drop = t.root().GetTable("analysis")->GetDouble("dropped_discharge_veh_per_s");
  EXPECT_GT(q_drop, 0.0);
  EXPECT_GT(q_drop, q_cap);
  EXPECT_THAT(fit, HasSubstr("# Above the measured capacity: no free bin loaded the zone"));
  // Bad input: exit 2, the file and field named, no output.
  const std::string out = P("no.toml");
  const Result a = RunVsl({"calibrate", "--microsim", P("missing.h5"), "--out", out});
  EXPECT_EQ(a.code, 2) << a.output;
  EXPECT_THAT(a.output, HasSubstr("missing.h5"));
  {
    vsl::io::H5File f = vsl::io::H5File::Create(P("other.h5"));
    f.WriteStringAttr("/", "config",
                      "[corridor]\nlength_m = 3000.0\n[zone]\nstart_m = 2000.0\nend_m = 2600.0\n");
    f.WriteStringAttr("/", "controller", "none");
    f.WriteDataset1D("/edie/x_m", {50.0, 150.0}, "m");
    f.Close();
  }
  const Result b = RunVsl({"calibrate", "--microsim", P("other.h5"), "--out", out});
  EXPECT_EQ(b.code, 2) << b.output;
  EXPECT_THAT(b.output, HasSubstr("other.h5: /edie/t_s: missing"));
  {
    vsl::io::H5File f = vsl::io::H5File::Create(P("badcfg.h5"));
    f.WriteStringAttr("/", "config", "[zone]\nstart_m = 9000.0\nend_m = 100.0\n");
    f.WriteStringAttr("/", "controller", "none");
    f.Close();
  }
  const Result d = RunVsl({"calibrate", "--microsim", P("badcfg.h5"), "--out", out});
  EXPECT_EQ(d.code, 2) << d.output;
  EXPECT_THAT(d.output, HasSubstr("badcfg.h5: / attribute config"));
  EXPECT_THAT(d.output, HasSubstr("zone.end_m"));
  // Runs from different corridors do not mix.
  const Result e =
      Run({"--controller", "none", "--set", "sim.duration_s=120", "--set", "corridor.length_m=3500",
           "--no-figures", "--quiet", "--out", P("long.h5")});
  ASSERT_EQ(e.code, 0) << e.output;
  const Result g =
      RunVsl({"calibrate", "--microsim", P("run.h5"), "--microsim", P("long.h5"), "--out", out});
  EXPECT_EQ(g.code, 2) << g.output;
  EXPECT_THAT(g.output, HasSubstr("long.h5: config corridor.length_m"));
  // Free flow only: no jam density to fit.
  const Result h = RunVsl({"calibrate", "--microsim", P("long.h5"), "--out", out});
  EXPECT_EQ(h.code, 2) << h.output;
  EXPECT_THAT(h.output, HasSubstr("long.h5: /edie/density_veh_per_m"));
  // A probe run alone gives no FD.
  const Result pr =
      Run({"--controller", "none", "--set", "sim.duration_s=120", "--set",
           "av.probe_speeds_mps=[5]", "--no-figures", "--quiet", "--out", P("probe.h5")});
  ASSERT_EQ(pr.code, 0) << pr.output;
  const Result q = RunVsl({"calibrate", "--microsim", P("probe.h5"), "--out", out});
  EXPECT_EQ(q.code, 2) << q.output;
  EXPECT_THAT(q.output, HasSubstr("probe.h5: /edie: every input is a probe run"));
  EXPECT_FALSE(fs::exists(out));
  const Result n = RunVsl({"calibrate", "--out", out});
  EXPECT_EQ(n.code, 2) << n.output;
  EXPECT_THAT(n.output, HasSubstr("--microsim is required"));
  // The count law's twin: the fitted piecewise-linear law, which `vsl analyze` reads.
  const std::string base = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";
  const Result tw = RunVsl(
      {"calibrate", "--microsim", P("run.h5"), "--twin-out", P("twin.toml"), "--twin-base", base});
  ASSERT_EQ(tw.code, 0) << tw.output;
  const std::string twin = vsl::testing::Slurp(P("twin.toml"));
  EXPECT_THAT(twin, HasSubstr("# Run records (none runs: FD and zone): " + P("run.h5")));
  EXPECT_THAT(twin, HasSubstr("congested_speed_limit_mps = "));
  EXPECT_THAT(twin, HasSubstr("passing = false"));
  const Result an = RunVsl({"analyze", "--config", P("twin.toml")});
  ASSERT_EQ(an.code, 0) << an.output;
  EXPECT_THAT(an.output, HasSubstr("metered_capacity_veh_per_s="));
}

// The paper's world (issue 25): calibrate -> the twin with the authors' law tabulated ->
// `vsl analyze`; and the twin's bad input.
TEST_F(MicrosimCliTest, CalibrateWritesThePaperWorldsTwin) {
  const std::string paper = std::string(VSL_SOURCE_DIR) + "/configs/microsim_paper.toml";
  const std::string base = std::string(VSL_SOURCE_DIR) + "/configs/default.toml";
  const std::vector<std::string> shorten = {
      "--set", "corridor.length_m=3000", "--set", "zone.start_m=2000",
      "--set", "zone.end_m=2600",        "--set", "planner.end_m=3000",
      "--set", "sim.duration_s=300",     "--set", "bottleneck.known_m=[2000.0]"};
  auto micro = [&](std::vector<std::string> extra, const std::string& out) {
    std::vector<std::string> a = {"microsim", "--config", paper, "--controller", "none"};
    a.insert(a.end(), shorten.begin(), shorten.end());
    a.insert(a.end(), extra.begin(), extra.end());
    for (const char* x : {"--no-figures", "--quiet", "--out"}) a.push_back(x);
    a.push_back(out);
    return RunVsl(a);
  };
  const Result m = micro({}, P("run.h5"));
  ASSERT_EQ(m.code, 0) << m.output;
  const Result c = RunVsl(
      {"calibrate", "--microsim", P("run.h5"), "--twin-out", P("twin.toml"), "--twin-base", base});
  ASSERT_EQ(c.code, 0) << c.output;
  const vsl::io::Config t = vsl::io::Config::LoadFile(P("twin.toml"));
  const auto road = t.root().GetTable("road");
  // The jam density is the humans' IDM's, 1 / (s0 + l) = 1 / 6 veh/m, to the bit.
  EXPECT_EQ(road->GetDouble("rho_max_veh_per_m"), 1.0 / 6.0);
  EXPECT_EQ(road->GetDouble("length_m"), 3000.0);
  EXPECT_EQ(t.root().GetTable("calibration")->GetString("run_records"), P("run.h5"));
  EXPECT_EQ(t.root().GetTable("calibration")->GetString("base_config"), base);
  const auto zones = road->GetTableArray("zone");
  ASSERT_EQ(zones.size(), 1u);
  const std::vector<double> k = zones[0].GetDoubleArray("table_density_veh_per_m");
  const std::vector<double> v = zones[0].GetDoubleArray("table_speed_mps");
  ASSERT_EQ(k.size(), 121u);
  ASSERT_EQ(v.size(), 121u);
  EXPECT_EQ(k.front(), 0.0);
  EXPECT_EQ(k.back(), 1.0 / 6.0);
  EXPECT_NEAR(v.front(), 0.6 * 33.0, 1e-12);      // c v0
  EXPECT_NEAR(v.back(), 0.6 * 6.0 / 1.0, 1e-12);  // c (s0 + l) / T
  EXPECT_EQ(zones[0].GetDouble("start_m"), 2000.0);
  EXPECT_EQ(t.root().GetTable("av")->GetString("law"), "car_following");
  EXPECT_EQ(t.root().GetTable("demand")->GetDoubleArray("inflow_veh_per_s"),
            (std::vector<double>{1492.0 / 3600.0}));
  const Result an = RunVsl({"analyze", "--config", P("twin.toml")});
  ASSERT_EQ(an.code, 0) << an.output;
  EXPECT_THAT(an.output, HasSubstr("metered_capacity_veh_per_s="));

  // Bad input: exit 2 naming the flag, file or key; nothing written.
  const std::string out = P("no.toml");
  const Result a = RunVsl({"calibrate", "--microsim", P("run.h5"), "--twin-out", out});
  EXPECT_EQ(a.code, 2) << a.output;
  EXPECT_THAT(a.output, HasSubstr("--twin-out needs --twin-base"));
  const Result b = RunVsl({"calibrate", "--microsim", P("run.h5"), "--twin-base", base});
  EXPECT_EQ(b.code, 2) << b.output;
  EXPECT_THAT(b.output, HasSubstr("--twin-base needs --twin-out"));
  const Result d = RunVsl({"calibrate", "--microsim", P("run.h5"), "--twin-out", out, "--twin-base",
                           P("missing.toml")});
  EXPECT_EQ(d.code, 2) << d.output;
  EXPECT_THAT(d.output, HasSubstr("missing.toml"));
  {
    std::ofstream f(P("thin.toml"));
    f << "[observation]\n[control]\n[agent]\n[reward]\n";
  }
  const Result e = RunVsl({"calibrate", "--microsim", P("run.h5"), "--out", P("fit.toml"),
                           "--twin-out", out, "--twin-base", P("thin.toml")});
  EXPECT_EQ(e.code, 2) << e.output;
  EXPECT_THAT(e.output, HasSubstr("thin.toml: missing table [train]"));
  EXPECT_FALSE(fs::exists(P("fit.toml")));  // neither output when one fails
  const Result pl = micro({"--set", "demand.mode=platoon", "--set", "demand.platoon_vehicles=20",
                           "--set", "sim.duration_s=300"},
                          P("platoon.h5"));
  ASSERT_EQ(pl.code, 0) << pl.output;
  const Result f =
      RunVsl({"calibrate", "--microsim", P("platoon.h5"), "--twin-out", out, "--twin-base", base});
  EXPECT_EQ(f.code, 2) << f.output;
  EXPECT_THAT(f.output, HasSubstr("demand.mode"));
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
