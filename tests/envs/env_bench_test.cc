// The env benchmark runs and reports a positive rate (no timing asserted).
#include "envs/env_bench.h"

#include <gtest/gtest.h>

#include "tests/envs/test_config.h"

namespace vsl::envs {
namespace {

TEST(EnvBench, ReportsPositiveRate) {
  vsl::io::Config cfg = vsl::io::Config::LoadFile(testing::DefaultConfigPath());
  const double rate = BenchEnvStepsPerSecond(cfg.root(), 4, 0.0, 1);
  EXPECT_GT(rate, 0.0);
  // The bare solver's share of an env step: 60 s at the CFL step 0.9 x 100 m / 30 m/s = 3 s
  // (4 substeps of 15 s, 5 steps each) on 100 cells.
  const EnvBenchResult r = BenchEnv(cfg.root(), 2, 0.0, 1);
  EXPECT_EQ(r.solver_steps_per_env_step, 20);
  EXPECT_EQ(r.cells, 100);
  EXPECT_EQ(r.env_steps, 2);
  EXPECT_GT(r.bare_env_steps_per_s, 0.0);
  EXPECT_THROW(BenchEnvStepsPerSecond(cfg.root(), 0, 0.0, 1), std::invalid_argument);
}

}  // namespace
}  // namespace vsl::envs
