// What a `vsl microsim` run leaves behind: the HDF5 record (atomic), the PNG figures (the
// paper's time-space speed diagram with the AV trajectories in black, and its
// density-throughput scatter of Edie cells coloured by AV share), and the printed
// comparison with the paper's table.
//
// HDF5 layout of one run (SI units, attribute "unit" on every dataset):
//   /edie/{x_m, t_s}                       cell centres of the Edie grid (100 m x 60 s)
//   /edie/{density_veh_per_m, flow_veh_per_s, speed_mps, av_share}   (t, x) row-major
//   /speed_map/{x_m, t_s, speed_mps}       the finer grid of the figure
//   /zone/{t_s, vehicles, speed_limit_mps} the zone law, every step
//   /av/{t_s, position_m, speed_mps}       AV trajectories (frames, avs), NaN off the road
//   /targets/{t_s, grid_m, target_mps, max_headway}  every plan sent (updates, grid)
//   /targets/{rho_b_veh_per_m, bottleneck_m, buffer_start_m, buffer_speed_mps} per update
//                                          (NaN when no standing bottleneck / no buffer;
//                                          rho_b as the design used it: one lane, i.e. the
//                                          policy's output / policy.lane_scale)
//   /metrics                               one-row table: the paper's rows, the zone probes,
//                                          the safety counts and the bookkeeping
//   /av_frame                              table of the Edie cells in every AV's frame
//                                          (microsim.h AvFrameCell, one row per cell)
//   /lanes/{t_s, vehicles, halting}        per lane, mean per output.edie_dt_s bin (bins,
//                                          lanes) (microsim.h LaneSeries); attribute
//                                          "lane_ids" on /lanes: the SUMO lane ids in
//                                          column order, space-separated
//   /standstill                            table: the 3 halting vehicles furthest
//                                          downstream on every lane at the end of the run
//                                          (microsim.h StandstillVehicle; lane indexes
//                                          /lanes' lane_ids; route 0 through, 1 exit, 2
//                                          on-ramp; the vehicle id is left out)
//   root attributes: vsl_version, config, units, controller, seed, lanes
// A multi-run summary (--seeds / several --controller) has /runs (one row per run,
// column controller_index into the root attribute "controllers") and attribute "files".
#ifndef VSL_SRC_MICROSIM_OUTPUT_H_
#define VSL_SRC_MICROSIM_OUTPUT_H_

#include <cstdint>
#include <string>
#include <vector>

#include "src/microsim/edie.h"
#include "src/microsim/metrics.h"
#include "src/microsim/microsim.h"

namespace vsl::microsim {

// The plans sent to the AVs, one row per update.
struct TargetLog {
  std::vector<double> t_s;
  std::vector<double> grid_m;
  std::vector<double> target_mps;   // (updates, grid)
  std::vector<double> max_headway;  // (updates, grid)
  std::vector<double> rho_b_veh_per_m, bottleneck_m, buffer_start_m, buffer_speed_mps;
  std::size_t updates() const { return t_s.size(); }
};

struct RunRecord {
  std::string controller;
  int64_t seed = 0;
  RunMetrics metrics;
  RunCounts counts;
  double wall_s = 0.0;
  double length_m = 0.0, duration_s = 0.0, speed_limit_mps = 30.0;
  EdieGrid edie, speed_map;
  ZoneSeries zone;
  AvTracks avs;
  std::vector<AvFrameCell> av_frame;
  LaneSeries lane_series;
  std::vector<StandstillVehicle> standstill;
  int lanes = 1;
  TargetLog targets;
};

// Copies what the record needs out of a finished simulation.
RunRecord MakeRunRecord(const Microsim& sim, const std::string& controller, int64_t seed,
                        double wall_s, TargetLog targets);

// Writes the run's HDF5 (layout above) atomically.
void WriteRunH5(const std::string& path, const RunRecord& r, const std::string& config_toml);
// Reads /metrics (and the bookkeeping) back: the multi-run parent gathers its children's.
RunMetrics ReadRunMetrics(const std::string& path, double* wall_s, RunCounts* counts);

// <prefix>.speed.png, <prefix>.edie.png and (runs with plan updates) <prefix>.target.png.
void WriteRunFigures(const std::string& prefix, const RunRecord& r);

// One controller's runs (one per seed), for the table.
struct ControllerRuns {
  std::string controller;
  std::vector<int64_t> seeds;
  std::vector<RunMetrics> runs;
};

// The paper's table (IDM baseline, Speed Planner) next to the mean over seeds of every
// controller, with the relative change against the first controller named "none" (when
// present) and the seed-to-seed standard deviation. authors_throughput (output.paper_table):
// the paper's bottleneck throughput sits beside the crossing-interval row (metrics.h, the
// authors' definition) instead of the count over the run.
std::string FormatComparisonTable(const std::vector<ControllerRuns>& rows,
                                  bool authors_throughput = false);

// Summary HDF5 of a multi-run invocation.
void WriteSummaryH5(const std::string& path, const std::vector<ControllerRuns>& rows,
                    const std::vector<std::string>& files, const std::string& config_toml);

// A grid of cells as /edie or /speed_map store them: centres and (t, x) row-major fields.
struct CellGrid {
  std::vector<double> x_m, t_s;
  std::vector<double> density_veh_per_m, flow_veh_per_s, speed_mps;  // nt * nx (may be empty)
  std::size_t nx() const { return x_m.size(); }
  std::size_t nt() const { return t_s.size(); }
};

// What `vsl calibrate` reads back from one run record (WriteRunH5's layout): the config it
// ran (text and parsed), the controller, /edie, /speed_map and, in a probe run
// (av.probe_speeds_mps), /av_frame.
struct RunRecordCells {
  std::string path;
  std::string config_toml;
  MicrosimOptions sim;
  std::string controller;
  CellGrid edie, speed_map;
  std::vector<AvFrameCell> frame;
  bool probe() const { return !sim.av.probe_speeds_mps.empty(); }
};
// vsl::InputError "<path>: <field>: <what>" on a missing or unreadable file, dataset,
// column or attribute, a grid of the wrong shape, a negative or non-finite Edie cell.
RunRecordCells ReadRunRecordCells(const std::string& path);

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_OUTPUT_H_
