// End-to-end tests of `vsl microsim` through the built binary (VSL_BINARY): bad input
// exits 2 naming the problem with no output written; short SUMO runs (a 3 km corridor,
// 10 simulated minutes) write the HDF5 record, the figures and the machine-readable line.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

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
  EXPECT_THAT(b.output, HasSubstr("outside the action bounds [0.15, 0.3]"));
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
  const Result n = Run({"--controller", "policy", "--out", P("m.h5")});
  EXPECT_EQ(n.code, 2) << n.output;
  EXPECT_THAT(n.output, HasSubstr("--policy is required"));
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

TEST_F(MicrosimCliTest, ShortConstantRunWritesRecordFiguresAndLine) {
  const Result r = Run({"--controller", "constant:0.26", "--seed", "3", "--out", P("m.h5")});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("controller=constant:0.26 throughput_veh_per_h="));
  EXPECT_THAT(r.output, HasSubstr(" speed_std_mph="));
  EXPECT_THAT(r.output, HasSubstr("vehicle_steps_per_s="));
  EXPECT_THAT(r.output, HasSubstr("paper IDM"));
  EXPECT_TRUE(fs::exists(P("m.speed.png")));
  EXPECT_TRUE(fs::exists(P("m.edie.png")));
  const vsl::io::H5File f = vsl::io::H5File::Open(P("m.h5"));
  EXPECT_EQ(f.ReadStringAttr("/", "controller"), "constant:0.26");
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

}  // namespace
