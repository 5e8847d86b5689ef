// The density channel in SUMO (issue 27): on the one-lane world, a development seed, the
// AVs' radar gaps against the Edie density, beside the FD of the segment speed. The report
// is printed (docs/results.md quotes it). Measured: on the free branch the gaps do not beat
// the FD here (about the same mean error, a lower correlation: one gap is one spacing
// sample, a segment speed averages 400 m x 60 s). The checks are what holds by
// construction: both estimators on the same cells, and the gaps' positive bias at low
// density (the mean of 1 / (g + L) over spacings is at least 1 / mean spacing, Jensen).
#include "src/closed_loop/density_channel.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "src/closed_loop/process_pool.h"
#include "src/io/config.h"

namespace vsl::closed_loop {
namespace {

TEST(DensityChannel, RadarGapsAgainstTheEdieDensityInSumo) {
  io::Config c = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/microsim.toml");
  LoopSetup s;
  s.sim = microsim::ParseMicrosimOptions(c);
  s.plan = control::ParseControlOptions(c);
  s.sim.output.figures = false;
  ScratchDir work("vsl_density_channel_test");
  const DensityChannelReport r = MeasureDensityChannel(s, /*seed=*/7, work.path());
  std::printf("%s", FormatDensityChannelReport(r).c_str());
  EXPECT_GT(r.updates, 80);
  ASSERT_GT(r.gaps_free.cells, 100);
  EXPECT_EQ(r.gaps_free.cells, r.fd_free.cells);
  EXPECT_EQ(r.gaps_all.cells, r.fd_all.cells);
  EXPECT_GT(r.gaps_free.bias, 0.0);  // Jensen, above
  // The channel tracks the density at all: correlated on the free branch, and over every
  // compared cell (queues included) closely.
  EXPECT_GT(r.gaps_free.correlation, 0.2);
  EXPECT_GT(r.gaps_all.correlation, 0.8);
  EXPECT_LT(r.gaps_free.mae, 2.0 * r.fd_free.mae);
  // The count channel has a value wherever an AV pinged in the segment, so on every cell
  // the gaps cover (same AVs), and it follows the density over the queues too.
  EXPECT_EQ(r.counts_all.cells, r.gaps_all.cells);
  EXPECT_GT(r.counts_all.correlation, 0.5);
  // ... but reads high on the free branch: a segment counts only once an AV is in it
  // (n >= 1, fusion.h), and there the expected count k L p is well below one.
  EXPECT_GT(r.counts_free.bias, r.gaps_free.bias);
}

}  // namespace
}  // namespace vsl::closed_loop
