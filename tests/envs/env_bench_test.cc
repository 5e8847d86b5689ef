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
  EXPECT_THROW(BenchEnvStepsPerSecond(cfg.root(), 0, 0.0, 1), std::invalid_argument);
}

}  // namespace
}  // namespace vsl::envs
