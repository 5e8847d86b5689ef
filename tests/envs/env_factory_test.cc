// Config parsing of the environment: defaults of the shipped config, strict keys, and bad
// values rejected with the key (and file:line) named.
#include "envs/env_factory.h"

#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "src/util/input_error.h"
#include "tests/envs/test_config.h"
#include "tests/util/error_of.h"

namespace vsl::envs {
namespace {

using testing::DefaultConfigPath;
using testing::LoadEnvConfig;

TEST(EnvFactory, ShippedConfigParsesAndUsesEveryKey) {
  const EnvConfig c = LoadEnvConfig();  // CheckAllKeysUsed inside
  EXPECT_EQ(c.control.interval_s, 60.0);
  EXPECT_EQ(c.av.penetration, 0.04);
  // The deployment pipeline: INRIX latency, AV pings, FD densities, the known zone head.
  EXPECT_EQ(c.observation.latency_s, 180.0);
  EXPECT_TRUE(c.observation.pings);
  EXPECT_EQ(c.observation.density_source, DensitySource::kFd);
  ASSERT_EQ(c.pipeline.locate.known_m.size(), 1u);
  EXPECT_EQ(c.pipeline.locate.known_m[0], c.road.zones[c.BottleneckZone()].start_m);
  EXPECT_TRUE(c.pipeline.locate.identify);
  const control::ControlOptions p = c.PipelineOptions();
  EXPECT_EQ(p.end_m, c.road.length_m);
  EXPECT_EQ(p.lane_nums, std::vector<int>{1});
  EXPECT_EQ(p.design.law.alpha, c.av.alpha);
  EXPECT_EQ(p.design.fd.gamma_mps, c.road.speed_limit_mps);
  EXPECT_GE(c.BottleneckZone(), 0);
  EXPECT_TRUE(c.road.zones[c.BottleneckZone()].dynamic);
  EXPECT_EQ(c.road.upstream, model::UpstreamBoundary::kInflow);
  EXPECT_GT(c.MaxEpisodeSteps(), 60);
}

TEST(EnvFactory, MakeVecEnvBuildsTheSpec) {
  vsl::io::Config cfg = vsl::io::Config::LoadFile(DefaultConfigPath());
  std::unique_ptr<VecEnv> env = MakeVecEnv(cfg.root(), 3, 1);
  cfg.IgnoreTables(kNonEnvTables);
  cfg.CheckAllKeysUsed();
  EXPECT_EQ(env->num_envs(), 3);
  // The shipped row: the last 4 observations (13 offsets each) and the last 4 rho_b.
  EXPECT_EQ(env->spec().obs_positions_m.size(), 13u);
  EXPECT_EQ(env->spec().obs_dim, 4 * 13 + 4);
  std::vector<float> obs;
  env->Reset(0, &obs);
  EXPECT_EQ(obs.size(), 3u * env->spec().obs_dim);
}

TEST(EnvFactory, TrainerTablesAreLeftToTheTrainer) {
  vsl::io::Config cfg = vsl::io::Config::LoadFile(DefaultConfigPath(), {"train.total_steps=10"});
  ParseEnvConfig(cfg.root());
  try {
    cfg.CheckAllKeysUsed();
    FAIL() << "train.total_steps should be unread";
  } catch (const InputError& e) {
    // The first unread table of the shipped config is one of the trainer's.
    const std::string what = e.what();
    bool names_trainer_table = false;
    for (const auto& t : kNonEnvTables)
      names_trainer_table = names_trainer_table || what.find("'" + t) != std::string::npos;
    EXPECT_TRUE(names_trainer_table) << what;
  }
}

TEST(EnvFactory, UnknownKeyIsRejected) {
  vsl::io::Config cfg = vsl::io::Config::LoadFile(DefaultConfigPath(), {"control.interval_sec=60"});
  ParseEnvConfig(cfg.root());
  cfg.IgnoreTables(kNonEnvTables);
  try {
    cfg.CheckAllKeysUsed();
    FAIL() << "unknown key accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("control.interval_sec"), std::string::npos) << e.what();
  }
}

// Each override must be rejected with an InputError naming `key`.
class BadValue : public ::testing::TestWithParam<std::pair<const char*, const char*>> {};

TEST_P(BadValue, IsRejectedNamingTheKey) {
  const auto [set, key] = GetParam();
  try {
    LoadEnvConfig({set});
    FAIL() << set << " was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << set << " -> " << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    EnvConfig, BadValue,
    ::testing::Values(
        std::make_pair("control.interval_s=0", "control.interval_s"),
        std::make_pair("control.interval_s=-60", "control.interval_s"),
        std::make_pair("control.substep_s=7", "control.substep_s"),
        std::make_pair("control.grid_step_m=0", "control.grid_step_m"),
        std::make_pair("control.cfl=1.5", "control.cfl"),
        std::make_pair("observation.latency_s=90", "observation.latency_s"),
        std::make_pair("observation.latency_s=-60", "observation.latency_s"),
        std::make_pair("observation.noise_std_mps=-1", "observation.noise_std_mps"),
        std::make_pair("observation.offsets_m=[0.0, -100.0]", "observation.offsets_m"),
        std::make_pair("observation.offsets_m=[]", "observation.offsets_m"),
        std::make_pair("observation.segment_length_m=0", "observation.segment_length_m"),
        std::make_pair("observation.segment_speed=harmonic", "observation.segment_speed"),
        std::make_pair("av.penetration=1.5", "av.penetration"),
        std::make_pair("av.penetration=-0.1", "av.penetration"),
        std::make_pair("av.alpha=1.0", "av.alpha"),
        std::make_pair("av.passing=false", "av.passing"),  // the alpha law: traffic passes
        std::make_pair("av.passing=maybe", "av.passing"),
        std::make_pair("action.rho_b_min_veh_per_m=0.3", "action.rho_b_max_veh_per_m"),
        std::make_pair("action.rho_b_max_veh_per_m=0.5", "action.rho_b_max_veh_per_m"),
        std::make_pair("action.rho_b_min_veh_per_m=0", "action.rho_b_min_veh_per_m"),
        std::make_pair("episode.duration_s=90", "episode.duration_s"),
        std::make_pair("episode.severity_max=0.5", "episode.severity_max"),
        std::make_pair("episode.severity_max=5", "episode.severity_max"),
        std::make_pair("episode.initial_density_max_veh_per_m=0.01",
                       "episode.initial_density_max_veh_per_m"),
        std::make_pair("demand.level_min=0", "demand.level_min"),
        std::make_pair("demand.times_s=[0.0, 10.0]", "demand.inflow_veh_per_s"),
        std::make_pair("demand.times_s=[0.0, 0.0, 1.0, 2.0, 3.0, 4.0]", "demand.times_s"),
        std::make_pair("boundary.upstream=free", "boundary.upstream"),
        std::make_pair("observation.density_source=radar", "observation.density_source"),
        std::make_pair("observation.pings=maybe", "observation.pings"),
        std::make_pair("observation.latency_s=360", "observation.latency_s"),  // > max age
        std::make_pair("buffer.queue_density_veh_per_m=0.5", "buffer.queue_density_veh_per_m"),
        std::make_pair("buffer.alpha=0.5", "buffer.alpha"),  // av.alpha is the design's
        std::make_pair("buffer.decel_mps2=0", "buffer.decel_mps2"),
        std::make_pair("bottleneck.persistence_updates=1", "bottleneck.persistence_updates"),
        std::make_pair("bottleneck.known_m=[9000.0, 8000.0]", "bottleneck.known_m"),
        std::make_pair("bottleneck.known_match_m=-1", "bottleneck.known_match_m"),
        std::make_pair("planner.end_m=5000", "planner.end_m"),  // the corridor is the road
        std::make_pair("planner.fusion_cell_m=0", "planner.fusion_cell_m"),
        std::make_pair("fd.gamma_mps=-3", "fd.gamma_mps"),
        std::make_pair("mpc.d_max_m=0", "mpc.d_max_m"),
        std::make_pair("smoothing.window_m=0", "smoothing.window_m"),
        std::make_pair("smoothing.kernel=box", "smoothing.kernel"),
        std::make_pair("reward.scale=0", "reward.scale"),
        // [calibration] (vsl calibrate --twin-out): strings, no other keys.
        std::make_pair("calibration.run_records=5", "calibration.run_records"),
        std::make_pair("calibration.source=x", "calibration.source"),
        // A tabulated zone law beside the piecewise-linear keys of configs/default.toml.
        std::make_pair("road.zone[0].table_speed_mps=[20.0, 10.0]", "road.zone[0]")));

// A 1 km road with one dynamic zone and an inflow boundary (17 lines): the smallest env
// config; the tables under test are appended.
std::string SmallCorridor() {
  return "[road]\nlength_m = 1000.0\ncells = 10\nrho_max_veh_per_m = 0.4\nspeed_limit_mps = 30.0\n"
         "[[road.zone]]\nstart_m = 500.0\nend_m = 700.0\nspeed_limit_mps = 30.0\ndynamic = true\n"
         "onset_density_veh_per_m = 0.05\nfull_density_veh_per_m = 0.2\n"
         "congested_speed_limit_mps = 20.0\n"
         "[boundary]\nupstream = \"inflow\"\ninflow_veh_per_s = 1.0\n";
}

TEST(EnvFactory, ErrorsCarryFileAndLine) {
  try {
    LoadEnvConfig({"observation.latency_s=90"});
    FAIL();
  } catch (const InputError& e) {
    // Overrides are reported as --set, file values with file:line.
    EXPECT_NE(std::string(e.what()).find("--set"), std::string::npos) << e.what();
  }
  vsl::io::Config cfg = vsl::io::Config::FromString(
      SmallCorridor() +
          "[control]\ninterval_s = 60.0\n"
          "[observation]\nlatency_s = 30.0\noffsets_m = [-100.0, 0.0]\n",
      "test.toml");
  try {
    ParseEnvConfig(cfg.root());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("test.toml:20"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("observation.latency_s"), std::string::npos) << e.what();
  }
  // A pipeline key's error carries its own file and line (the control layer's parser, one
  // way to attach them: io::WithKeyLocations).
  vsl::io::Config cfg2 =
      vsl::io::Config::FromString(SmallCorridor() + "[buffer]\ndecel_mps2 = -1.0\n", "test2.toml");
  try {
    ParseEnvConfig(cfg2.root());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("test2.toml:18: key 'buffer.decel_mps2'"),
              std::string::npos)
        << e.what();
  }
}

// The key lists of every env table (env_factory.cc): types, bounds, names of a closed set
// and unknown keys, in the wording of the hand-written parser they replaced.
TEST(EnvFactory, ErrorMessagesOfEveryTable) {
  const std::string base = SmallCorridor();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[demand]\ntimes_s = 3\n",
       "e.toml:18: key 'demand.times_s': expected an array of numbers, got integer"},
      {"[demand]\nlevel_min = \"low\"\n",
       "e.toml:18: key 'demand.level_min': expected a number, got string"},
      {"[episode]\nduration_s = \"long\"\n",
       "e.toml:18: key 'episode.duration_s': expected a number, got string"},
      {"[episode]\nseverity_max = -1.0\n",
       "e.toml:18: key 'episode.severity_max': value -1 must be finite and >= 0"},
      {"[episode]\nbogus = 1\n", "e.toml:18: key 'episode.bogus': unknown key"},
      {"[control]\ncfl = \"high\"\n",
       "e.toml:18: key 'control.cfl': expected a number, got string"},
      {"[observation]\nsegment_speed = \"median\"\n",
       "e.toml:18: key 'observation.segment_speed': unknown value \"median\" (expected one of "
       "\"space_mean\", \"cell_mean\")"},
      {"[observation]\ndensity_source = \"radar\"\n",
       "e.toml:18: key 'observation.density_source': unknown value \"radar\" (expected one of "
       "\"fd\", \"model\")"},
      {"[observation]\nmemory_snapshots = 3000000000\n",
       "e.toml:18: key 'observation.memory_snapshots': value 3000000000 out of range [-1e9, 1e9]"},
      {"[observation]\npings = 1\n",
       "e.toml:18: key 'observation.pings': expected true or false, got integer"},
      {"[observation]\npredictor = 3\n",
       "e.toml:18: key 'observation.predictor': expected a string, got integer"},
      {"[action]\noff_band_veh_per_m = \"wide\"\n",
       "e.toml:18: key 'action.off_band_veh_per_m': expected a number, got string"},
      {"[reward]\nscale = \"big\"\n",
       "e.toml:18: key 'reward.scale': expected a number, got string"},
      {"[av]\nlaw = \"idm\"\n",
       "e.toml:18: key 'av.law': unknown value \"idm\" (expected one of \"alpha\", "
       "\"car_following\")"},
      {"[av]\npassing = \"no\"\n",
       "e.toml:18: key 'av.passing': expected true or false, got string"},
      {"[av]\npenetration = 2.0\n", "e.toml:18: key 'av.penetration': value 2 must be in [0, 1]"},
      {"[calibration]\nworld = 3\n",
       "e.toml:18: key 'calibration.world': expected a string, got integer"},
  };
  for (const auto& [text, want] : cases) {
    const std::string got = ::vsl::test::ErrorOf([&] {
      const vsl::io::Config c = vsl::io::Config::FromString(base + text, "e.toml");
      ParseEnvConfig(c.root());
      c.CheckAllKeysUsed();
    });
    EXPECT_EQ(got, want) << text;
  }
}

// Issue 26: the "off" band and the guard, with their file and line.
TEST(EnvFactory, OffBandAndGuardKeys) {
  const std::string base = SmallCorridor();
  auto error = [&](const std::string& tail) {
    vsl::io::Config cfg = vsl::io::Config::FromString(base + tail, "t.toml");
    try {
      ParseEnvConfig(cfg.root());
      cfg.CheckAllKeysUsed();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  for (const char* bad : {"-0.01", "1e-9", "nan"}) {
    const std::string e = error(std::string("[action]\noff_band_veh_per_m = ") + bad + "\n");
    EXPECT_NE(e.find("t.toml:18: key 'action.off_band_veh_per_m'"), std::string::npos) << e;
  }
  const std::string g = error("[guard]\nenabled = \"yes\"\n");
  EXPECT_NE(g.find("t.toml:18: key 'guard.enabled'"), std::string::npos) << g;
  // Absent: no "off", no guard; present: the range's top, the guard on by default.
  vsl::io::Config plain = vsl::io::Config::FromString(base, "t.toml");
  const EnvConfig p = ParseEnvConfig(plain.root());
  EXPECT_FALSE(p.action.OffAbove().has_value());
  EXPECT_FALSE(p.PipelineOptions().guard.enabled);
  vsl::io::Config off =
      vsl::io::Config::FromString(base + "[action]\noff_band_veh_per_m = 0.02\n", "t.toml");
  const EnvConfig o = ParseEnvConfig(off.root());
  ASSERT_TRUE(o.action.OffAbove().has_value());
  EXPECT_EQ(*o.action.OffAbove(), o.action.rho_b_max_veh_per_m);
  EXPECT_EQ(o.action.High(), o.action.rho_b_max_veh_per_m + 0.02);
  EXPECT_TRUE(o.PipelineOptions().guard.enabled);
  vsl::io::Config unguarded = vsl::io::Config::FromString(
      base + "[action]\noff_band_veh_per_m = 0.02\n[guard]\nenabled = false\n", "t.toml");
  EXPECT_FALSE(ParseEnvConfig(unguarded.root()).PipelineOptions().guard.enabled);
}

TEST(EnvFactory, MinimalConfigUsesDefaultsAndConstantDemand) {
  vsl::io::Config cfg = vsl::io::Config::FromString(
      "[road]\nlength_m = 1000.0\ncells = 10\nrho_max_veh_per_m = 0.4\nspeed_limit_mps = 30.0\n"
      "[[road.zone]]\nstart_m = 500.0\nend_m = 700.0\nspeed_limit_mps = 30.0\ndynamic = true\n"
      "onset_density_veh_per_m = 0.05\nfull_density_veh_per_m = 0.2\n"
      "congested_speed_limit_mps = 20.0\n"
      "[boundary]\nupstream = \"inflow\"\ninflow_veh_per_s = 1.25\n",
      "min.toml");
  const EnvConfig c = ParseEnvConfig(cfg.root());
  cfg.CheckAllKeysUsed();
  EXPECT_TRUE(c.demand.times_s.empty());
  EXPECT_EQ(c.demand.Rate(123.0), 1.25);
  EXPECT_DOUBLE_EQ(c.demand.Integral(0.0, 60.0), 75.0);
}

}  // namespace
}  // namespace vsl::envs
