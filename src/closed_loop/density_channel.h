// The density channel in SUMO (issue 27, item 1: "measure the channel where the free branch
// is flat"). On a speed-only TSE the density comes from the FD of the speed; an IDM lane
// stays near its desired speed up to critical density, so that density is blind on the
// free branch. The AVs' radar gaps (Microsim AvPing::gap_m) give the density where AVs drove
// (control/fusion.h, planner.density_channel). This runs one uncontrolled simulation and
// compares, on every Edie cell (output.edie_dx_m x edie_dt_s) that an AV with a gap drove
// through in the fusion window ending with the cell's interval:
//   edie  the cell's Edie density (total time in the cell / its area, veh/m of the corridor);
//   gaps  the mean of the fusion cells' gap densities inside the Edie cell (FuseLanes with
//         density_channel on, lanes_per_profile = the corridor's lanes);
//   fd    the planner FD's density of the interval's fresh segment speed at the cell centre
//         (Microsim::SegmentSpeeds, no latency: the comparison is of the estimators);
//   counts the count channel alone (the same pings without their gaps, FuseLanes with
//         count_penetration = demand.av_share: the AVs' pings per segment over the AV share,
//         fusion.h), on the same cells where it has a value (SUMO draws each vehicle's
//         type, so the count carries the binomial noise of the AV share).
// "Free" cells are those whose Edie speed is at least free_speed_fraction of the corridor
// speed limit: the flat part of the free branch. (tests/closed_loop/density_channel_test.cc
// prints the report of configs/microsim.toml, seed 7.)
#ifndef VSL_SRC_CLOSED_LOOP_DENSITY_CHANNEL_H_
#define VSL_SRC_CLOSED_LOOP_DENSITY_CHANNEL_H_

#include <cstdint>
#include <string>

#include "src/closed_loop/microsim_loop.h"

namespace vsl::closed_loop {

struct EstimatorError {
  int cells = 0;
  double mean_edie = 0.0;    // veh/m
  double bias = 0.0;         // mean(estimate - edie), veh/m
  double mae = 0.0;          // mean |estimate - edie|, veh/m
  double correlation = 0.0;  // Pearson's r with edie
};

struct DensityChannelReport {
  EstimatorError gaps_free, fd_free;       // free cells
  EstimatorError gaps_all, fd_all;         // every compared cell
  EstimatorError counts_free, counts_all;  // the count channel, where it has a value
  int updates = 0;
};

DensityChannelReport MeasureDensityChannel(const LoopSetup& s, int64_t seed,
                                           const std::string& work_dir,
                                           double free_speed_fraction = 0.8);

// "estimator=gaps cells=N mean_edie=... bias=... mae=... r=..." lines of the report.
std::string FormatDensityChannelReport(const DensityChannelReport& r);

}  // namespace vsl::closed_loop

#endif  // VSL_SRC_CLOSED_LOOP_DENSITY_CHANNEL_H_
