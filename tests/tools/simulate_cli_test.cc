// End-to-end tests of `vsl simulate`: runs the built binary (VSL_BINARY) on the shipped
// configs (VSL_SOURCE_DIR/configs) and on broken variants of them.
#include <dirent.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "src/io/hdf5_io.h"
#include "tests/tools/cli_test_util.h"

namespace {

using ::testing::HasSubstr;

const std::string kConfigs = std::string(VSL_SOURCE_DIR) + "/configs/";

using vsl::testing::Result;
using vsl::testing::RunVsl;
using vsl::testing::Slurp;

class SimulateCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = ::testing::TempDir() + "/vsl_sim_cli_XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
    out_ = dir_ + "/out.h5";
  }
  void TearDown() override {
    for (const auto& f : Listing()) std::remove((dir_ + "/" + f).c_str());
    ::rmdir(dir_.c_str());
  }
  std::vector<std::string> Listing() const {
    std::vector<std::string> names;
    if (DIR* d = ::opendir(dir_.c_str())) {
      while (dirent* e = ::readdir(d)) {
        const std::string n = e->d_name;
        if (n != "." && n != "..") names.push_back(n);
      }
      ::closedir(d);
    }
    return names;
  }
  // Writes text as a config in the test directory and returns its path.
  std::string WriteConfig(const std::string& text, const std::string& name = "c.toml") {
    const std::string p = dir_ + "/" + name;
    std::ofstream(p) << text;
    return p;
  }
  // A shipped config with the first occurrence of `from` replaced by `to`.
  std::string EditedConfig(const std::string& base, const std::string& from,
                           const std::string& to) {
    std::string text = Slurp(kConfigs + base);
    const auto pos = text.find(from);
    EXPECT_NE(pos, std::string::npos) << from;
    if (pos != std::string::npos) text.replace(pos, from.size(), to);
    return WriteConfig(text);
  }
  // Expects exit 2, every expected substring in the message, and no output or temporary.
  void ExpectBadInput(const std::vector<std::string>& args,
                      const std::vector<std::string>& expect) {
    const Result r = RunVsl(args);
    EXPECT_EQ(r.code, 2) << r.output;
    for (const auto& e : expect) EXPECT_THAT(r.output, HasSubstr(e));
    for (const auto& f : Listing()) {
      EXPECT_EQ(f.find("out.h5"), std::string::npos) << "left behind: " << f;
    }
  }
  std::vector<std::string> Args(const std::string& config) const {
    return {"simulate", "--config", config, "--out", out_};
  }

  std::string dir_;
  std::string out_;
};

TEST_F(SimulateCliTest, HelpExitsZero) {
  const Result r = RunVsl({"simulate", "--help"});
  EXPECT_EQ(r.code, 0);
  EXPECT_THAT(r.output, HasSubstr("--config"));
  EXPECT_THAT(r.output, HasSubstr("--out"));
  EXPECT_THAT(r.output, HasSubstr("--set"));
  EXPECT_THAT(r.output, HasSubstr("--threads"));
}

TEST_F(SimulateCliTest, CommandLineErrorsExitTwo) {
  ExpectBadInput({"simulate", "--out", out_}, {"--config"});
  ExpectBadInput({"simulate", "--config", kConfigs + "riemann_shock.toml"}, {"--out"});
  ExpectBadInput(
      {"simulate", "--config", kConfigs + "riemann_shock.toml", "--out", out_, "--bogus"},
      {"--bogus"});
  ExpectBadInput(
      {"simulate", "--config", kConfigs + "riemann_shock.toml", "--out", out_, "--threads", "-3"},
      {"--threads"});
}

TEST_F(SimulateCliTest, UnreadableAndNonTomlConfigs) {
  ExpectBadInput(Args(dir_ + "/missing.toml"), {"missing.toml", "cannot read"});
  ExpectBadInput(Args(dir_), {"cannot read"});
  const std::string bad = WriteConfig("[road\nlength_m = 1\n", "bad.toml");
  ExpectBadInput(Args(bad), {"bad.toml:1", "not valid TOML"});
}

TEST_F(SimulateCliTest, UnknownKeyNamedWithLine) {
  const std::string c =
      EditedConfig("riemann_shock.toml", "cfl = 0.9", "cfl = 0.9\ncfl_typo = 1.0");
  ExpectBadInput(Args(c), {"c.toml:", "key 'sim.cfl_typo'", "unknown key"});
  ExpectBadInput({"simulate", "--config", kConfigs + "riemann_shock.toml", "--out", out_, "--set",
                  "sim.nope=1"},
                 {"--set", "key 'sim.nope'", "unknown key"});
}

TEST_F(SimulateCliTest, WrongTypeMissingKeyUnknownEnum) {
  ExpectBadInput(Args(EditedConfig("riemann_shock.toml", "cells = 400", "cells = \"400\"")),
                 {"c.toml:", "key 'road.cells'", "expected an integer"});
  ExpectBadInput(Args(EditedConfig("riemann_shock.toml", "t_final_s = 60.0", "")),
                 {"key 'sim.t_final_s'", "missing"});
  ExpectBadInput(
      Args(EditedConfig("riemann_shock.toml", "upstream = \"free\"", "upstream = \"sideways\"")),
      {"key 'boundary.upstream'", "sideways"});
  ExpectBadInput(
      Args(EditedConfig("riemann_shock.toml", "downstream = \"free\"", "downstream = \"wall\"")),
      {"key 'boundary.downstream'", "wall"});
}

struct OutOfRange {
  const char* config;
  const char* from;
  const char* to;
  const char* key;
};

class SimulateRangeTest : public SimulateCliTest,
                          public ::testing::WithParamInterface<OutOfRange> {};

TEST_P(SimulateRangeTest, ExitsTwoNamingKeyAndLine) {
  const OutOfRange& c = GetParam();
  ExpectBadInput(Args(EditedConfig(c.config, c.from, c.to)),
                 {std::string("key '") + c.key + "'", "c.toml:"});
}

INSTANTIATE_TEST_SUITE_P(
    AllCases, SimulateRangeTest,
    ::testing::Values(
        OutOfRange{"riemann_shock.toml", "cells = 400", "cells = 1", "road.cells"},
        OutOfRange{"riemann_shock.toml", "cfl = 0.9", "cfl = 1.2", "sim.cfl"},
        OutOfRange{"riemann_shock.toml", "cfl = 0.9", "cfl = 0", "sim.cfl"},
        OutOfRange{"riemann_moving_bottleneck.toml", "alpha = 0.6", "alpha = 1.0", "av[0].alpha"},
        OutOfRange{"riemann_moving_bottleneck.toml", "position_m = 1000.0", "position_m = 3500.0",
                   "av[0].position_m"},
        OutOfRange{"riemann_shock.toml", "density_veh_per_m = 0.3", "density_veh_per_m = 0.41",
                   "initial.piece[0].density_veh_per_m"},
        OutOfRange{"riemann_shock.toml", "density_veh_per_m = 0.05", "density_veh_per_m = -0.05",
                   "initial.density_veh_per_m"},
        OutOfRange{"riemann_speed_jump.toml", "end_m = 3000.0", "end_m = 3100.0",
                   "road.zone[0].end_m"},
        OutOfRange{"riemann_speed_jump.toml", "start_m = 1500.0", "start_m = 3000.0",
                   "road.zone[0].end_m"},
        OutOfRange{"riemann_shock.toml", "output_every_s = 1.0", "output_every_s = 0.0",
                   "sim.output_every_s"},
        OutOfRange{"corridor.toml", "congested_speed_limit_mps = 12.0",
                   "congested_speed_limit_mps = 40.0", "road.zone[0].congested_speed_limit_mps"},
        OutOfRange{"corridor.toml", "inflow_veh_per_s = 2.5", "inflow_veh_per_s = -1.0",
                   "boundary.inflow_veh_per_s"},
        // The one-lane AV law (issue 16): an unknown law, and its parameters.
        OutOfRange{"riemann_moving_bottleneck.toml", "alpha = 0.6", "law = \"sideways\"",
                   "av[0].law"},
        OutOfRange{"riemann_moving_bottleneck.toml", "alpha = 0.6",
                   "law = \"car_following\"\njam_spacing_m = 0\ntime_headway_s = 1.2",
                   "av[0].jam_spacing_m"},
        OutOfRange{"riemann_moving_bottleneck.toml", "alpha = 0.6",
                   "law = \"car_following\"\njam_spacing_m = 7.0", "av[0].time_headway_s"}),
    // Readable test names: the key the case breaks, e.g. "3_av_0__alpha".
    [](const ::testing::TestParamInfo<OutOfRange>& info) {
      std::string name = std::to_string(info.index) + "_" + info.param.key;
      for (char& c : name)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      return name;
    });

TEST_F(SimulateCliTest, DynamicLawKeysRequiredOrRejected) {
  ExpectBadInput(Args(EditedConfig("corridor.toml", "onset_density_veh_per_m = 0.1", "")),
                 {"key 'road.zone[0].onset_density_veh_per_m'", "missing"});
  ExpectBadInput(Args(EditedConfig("corridor.toml", "dynamic = true", "dynamic = false")),
                 {"key 'road.zone[0].onset_density_veh_per_m'", "dynamic = true"});
}

TEST_F(SimulateCliTest, BadOverridesAndOutputPath) {
  const std::string c = kConfigs + "riemann_shock.toml";
  ExpectBadInput({"simulate", "--config", c, "--out", out_, "--set", "sim.cfl"},
                 {"--set 'sim.cfl'"});
  ExpectBadInput({"simulate", "--config", c, "--out", out_, "--set", "sim.cfl=3"},
                 {"--set", "key 'sim.cfl'"});
  ExpectBadInput({"simulate", "--config", c, "--out", out_, "--set", "road.cells.x=3"},
                 {"--set 'road.cells.x=3'"});
  ExpectBadInput({"simulate", "--config", c, "--out", dir_ + "/no/such/dir/out.h5"},
                 {"--out", "does not exist"});
}

TEST_F(SimulateCliTest, BadInputKeepsAnExistingOutput) {
  std::ofstream(out_) << "previous";
  const Result r = RunVsl({"simulate", "--config", kConfigs + "riemann_shock.toml", "--out", out_,
                           "--set", "sim.cfl=3"});
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(Slurp(out_), "previous");
  EXPECT_EQ(Listing().size(), 1u);
}

// Mass balance per frame: mass(t_k) - mass(0) = inflow(t_k) - outflow(t_k), relative 1e-9.
void ExpectMassBalance(const vsl::io::FieldRecord& r, double dx) {
  auto mass = [&](int k) {
    double s = 0.0;
    for (int j = 0; j < r.cells; ++j) s += r.density[k * r.cells + j];
    return s * dx;
  };
  const double m0 = mass(0);
  for (int k = 0; k < r.frames(); ++k) {
    const double mk = mass(k);
    const double scale = std::max({m0, mk, r.inflow[k], r.outflow[k]});
    EXPECT_LE(std::fabs((mk - m0) - (r.inflow[k] - r.outflow[k])), 1e-9 * scale) << "frame " << k;
    EXPECT_GE(r.queue[k], -1e-9 * scale);
  }
}

TEST_F(SimulateCliTest, MovingBottleneckRunWritesTheLayout) {
  const Result r = RunVsl(Args(kConfigs + "riemann_moving_bottleneck.toml"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("61 frames"));
  EXPECT_THAT(r.output, HasSubstr("balance error"));
  EXPECT_EQ(Listing(), std::vector<std::string>{"out.h5"});  // no temporary left

  vsl::io::H5File f = vsl::io::H5File::Open(out_);
  EXPECT_EQ(f.ReadDataset("/x").dims, std::vector<size_t>{400});
  EXPECT_EQ(f.ReadDataset("/t").dims, std::vector<size_t>{61});
  EXPECT_EQ(f.ReadDataset("/density").dims, (std::vector<size_t>{61, 400}));
  EXPECT_EQ(f.ReadDataset("/speed").dims, (std::vector<size_t>{61, 400}));
  EXPECT_EQ(f.ReadDataset("/av/position").dims, (std::vector<size_t>{61, 1}));
  EXPECT_EQ(f.ReadDataset("/av/speed").dims, (std::vector<size_t>{61, 1}));
  for (const char* c : {"/counts/inflow", "/counts/outflow", "/counts/queue"})
    EXPECT_EQ(f.ReadDataset(c).dims, std::vector<size_t>{61}) << c;
  EXPECT_EQ(f.ReadStringAttr("/", "vsl_version"), VSL_VERSION);
  EXPECT_THAT(f.ReadStringAttr("/", "config"), HasSubstr("max_speed_mps = 9"));
  EXPECT_THAT(f.ReadStringAttr("/", "units"), HasSubstr("veh/m"));
  EXPECT_EQ(f.ReadStringAttr("/density", "unit"), "veh/m");

  const vsl::io::FieldRecord rec = vsl::io::ReadFieldRecord(f, "/");
  EXPECT_EQ(rec.t.front(), 0.0);
  EXPECT_EQ(rec.t.back(), 60.0);
  EXPECT_DOUBLE_EQ(rec.x.front(), 3.75);
  EXPECT_DOUBLE_EQ(rec.x.back(), 3000.0 - 3.75);
  for (double v : rec.density) {
    EXPECT_GE(v, 0.0);
    EXPECT_LE(v, 0.4);
  }
  // The AV drives at V = 9 m/s behind its non-classical shock: it ends near 1540 m.
  EXPECT_NEAR(rec.av_position.back(), 1000.0 + 9.0 * 60.0, 1.0);
  EXPECT_DOUBLE_EQ(rec.av_speed.back(), 9.0);
  ExpectMassBalance(rec, 7.5);
}

TEST_F(SimulateCliTest, CarFollowingAvLetsThroughItsPlatoonFlow) {
  // The one-lane law on the moving-bottleneck scenario: the AV at 9 m/s passes
  // q_cf(9) = 9 / (7 + 9 * 1.2) veh/s into the cell just ahead of it.
  const std::string cfg = EditedConfig("riemann_moving_bottleneck.toml", "alpha = 0.6",
                                       "law = \"car_following\"\njam_spacing_m = 1.75\n"
                                       "time_headway_s = 0.3");
  const Result r = RunVsl(Args(cfg));
  ASSERT_EQ(r.code, 0) << r.output;
  const vsl::io::FieldRecord rec = vsl::io::ReadFieldRecord(vsl::io::H5File::Open(out_), "/");
  EXPECT_DOUBLE_EQ(rec.av_speed.back(), 9.0);
  const std::size_t nx = rec.x.size(), last = rec.t.size() - 1;
  const double dx = rec.x[1] - rec.x[0];
  const std::size_t j = static_cast<std::size_t>(rec.av_position.back() / dx) + 2;
  const double rho = rec.density[last * nx + j];
  const double q = 30.0 * rho * (1.0 - rho / 0.4);     // the scenario's Greenshields FD
  EXPECT_NEAR(q, 9.0 / (1.75 + 9.0 * 0.3), 1e-4 * q);  // the scheme's smearing near the shock
  ExpectMassBalance(rec, 7.5);
}

TEST_F(SimulateCliTest, CorridorWithInflowAndDynamicZoneBalancesMass) {
  const Result r = RunVsl({"simulate", "--config", kConfigs + "corridor.toml", "--out", out_,
                           "--set", "sim.t_final_s=305", "--set", "sim.output_every_s=10"});
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("32 frames"));  // 0, 10, ..., 300, 305
  vsl::io::H5File f = vsl::io::H5File::Open(out_);
  const vsl::io::FieldRecord rec = vsl::io::ReadFieldRecord(f, "/");
  ASSERT_EQ(rec.frames(), 32);
  EXPECT_EQ(rec.t[30], 300.0);
  EXPECT_EQ(rec.t.back(), 305.0);
  EXPECT_EQ(rec.avs, 4);
  EXPECT_GT(rec.inflow.back(), 0.0);
  EXPECT_THAT(f.ReadStringAttr("/", "config"), HasSubstr("305"));  // effective config
  ExpectMassBalance(rec, 10.0);
}

TEST_F(SimulateCliTest, EveryShippedScenarioRuns) {
  for (const char* c : {"riemann_shock.toml", "riemann_rarefaction.toml", "riemann_speed_jump.toml",
                        "riemann_moving_bottleneck.toml"}) {
    const Result r = RunVsl(Args(kConfigs + c));
    EXPECT_EQ(r.code, 0) << c << ": " << r.output;
    vsl::io::H5File f = vsl::io::H5File::Open(out_);
    ExpectMassBalance(vsl::io::ReadFieldRecord(f, "/"), 7.5);
    f.Close();
    std::remove(out_.c_str());
  }
}

TEST_F(SimulateCliTest, ThreadCountDoesNotChangeResults) {
  std::vector<double> first;
  for (const char* t : {"1", "2"}) {
    const Result r = RunVsl({"simulate", "--config", kConfigs + "riemann_moving_bottleneck.toml",
                             "--out", out_, "--threads", t});
    ASSERT_EQ(r.code, 0) << r.output;
    vsl::io::H5File f = vsl::io::H5File::Open(out_);
    const std::vector<double> d = f.ReadDataset("/density").data;
    if (first.empty())
      first = d;
    else
      EXPECT_EQ(d, first);
    EXPECT_THAT(f.ReadStringAttr("/", "config"), HasSubstr(std::string("threads = ") + t));
  }
}

}  // namespace
