// The density channel in SUMO (issue 27): on the one-lane world, a development seed, the
// AVs' radar gaps track the Edie density where the free branch is flat better than the FD
// of the segment speed does. The report is printed: docs/results.md quotes it.
#include "src/closed_loop/density_channel.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "src/closed_loop/process_pool.h"
#include "src/io/config.h"

namespace vsl::closed_loop {
namespace {

TEST(DensityChannel, RadarGapsTrackTheEdieDensityOnTheFlatFreeBranch) {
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
  // The flat free branch: the FD of a speed near the limit cannot see the density.
  EXPECT_LT(r.gaps_free.mae, r.fd_free.mae);
  EXPECT_GT(r.gaps_free.correlation, r.fd_free.correlation);
}

}  // namespace
}  // namespace vsl::closed_loop
