// BenchSimulator: counts the work it claims (no timing assertions) and validates options.
#include "src/model/bench_simulator.h"

#include <gtest/gtest.h>

#include <cmath>

#include "src/util/input_error.h"

namespace vsl::model {
namespace {

TEST(BenchSimulatorTest, CountsCellUpdates) {
  SimBenchOptions o;
  o.envs = 3;
  o.cells = 100;
  o.avs = 2;
  o.seconds = 10.0;
  o.min_wall_s = 0.0;
  const SimBenchResult r = BenchSimulator(o);
  const double dt = 0.9 * 30.0 / 30.0;  // dx = 30 m, gamma = 30 m/s
  const int64_t steps = static_cast<int64_t>(std::ceil(10.0 / dt));
  EXPECT_EQ(r.repetitions, 1);
  EXPECT_EQ(r.cell_updates, 3 * 100 * steps);
  EXPECT_EQ(r.bare_cell_updates, 3 * 100 * steps);
  EXPECT_GT(r.cell_updates_per_s, 0.0);
  EXPECT_GT(r.bare_cell_updates_per_s, 0.0);
  EXPECT_GT(r.checksum, 0.0);
}

TEST(BenchSimulatorTest, RejectsBadOptions) {
  SimBenchOptions o;
  o.envs = 0;
  EXPECT_THROW(BenchSimulator(o), InputError);
  o = SimBenchOptions();
  o.cells = 1;
  EXPECT_THROW(BenchSimulator(o), InputError);
}

TEST(BenchSimulatorTest, FormatsTheReport) {
  SimBenchOptions o;
  o.envs = 2;
  o.cells = 10;
  o.avs = 1;
  o.seconds = 30;
  SimBenchResult r;
  r.cell_updates_per_s = 2e8;
  r.bare_cell_updates_per_s = 4e8;
  r.isa = "avx2";
  r.bare_isa = "avx512";
  EXPECT_EQ(FormatSimBench(o, r, 2),
            "cell_updates_per_s=2e+08\n"
            "bare_cell_updates_per_s=4e+08\n"
            "isa=avx2\n"
            "bare_isa=avx512\n"
            "# simulator: 2 roads x 10 cells, 1 AVs/road, 30 s simulated, 2 hw threads, avx2 "
            "path: 2e+08 cell updates/s (bare Godunov loop, avx512 path, 4e+08; ratio 0.50)\n");
}

}  // namespace
}  // namespace vsl::model
