// Planner inputs (DESIGN.md section 8): INRIX-like segment speeds and vehicle pings, read
// from strict CSV (src/io/csv.h) and checked cell by cell. Every rejection is a
// vsl::InputError "<file>:<line>: row <r>, column '<name>': <what>" (exit 2).
#ifndef VSL_SRC_PLANNER_TSE_IO_H_
#define VSL_SRC_PLANNER_TSE_IO_H_

#include <cstddef>
#include <string>
#include <vector>

#include "src/control/control_options.h"
#include "src/control/tse.h"

namespace vsl::planner {

// The snapshot and ping types are the control layer's (src/control/tse.h).
using control::Ping;
using control::TseSnapshot;

struct TseReadResult {
  std::vector<TseSnapshot> snapshots;  // oldest first, times strictly increasing
  std::size_t rows = 0;                // data rows read
  std::size_t ignored_outside = 0;     // rows outside [start_m, end_m], dropped
};

// Reads `time_s,position_m,speed_mps` (any column order). Rows are grouped into snapshots
// by equal time_s; the file must be sorted by time (non-decreasing) and, within a
// snapshot, by strictly increasing position (a duplicate or unsorted position is an
// error naming the row). Each value must be finite; speeds in [0, max_speed_mps]. Rows
// outside the corridor are counted and dropped (after these checks); a snapshot with no
// row inside the corridor, or a file without data rows, is an error.
TseReadResult ReadTseCsv(const std::string& path, const control::ControlOptions& opts);
TseReadResult ParseTseCsv(const std::string& text, const std::string& source_name,
                          const control::ControlOptions& opts);

// Reads `vehicle_id,time_s,position_m,lane,speed_mps[,gap_m]`. vehicle_id non-empty (held as
// its VehicleKey; two different ids with one key are an error naming both); time and
// position finite; lane an integer; speed finite in [0, max_speed_mps]; gap_m (optional
// column, issue 27's density channel: the space gap to the leader, m) empty (no leader in
// range) or finite in [0, planner.max_gap_m]. Files without the column load as before
// (no gaps). A header without rows is valid (no pings). Corridor, lane and time-window
// filtering is the planner's job.
std::vector<Ping> ReadPingsCsv(const std::string& path, const control::ControlOptions& opts);
std::vector<Ping> ParsePingsCsv(const std::string& text, const std::string& source_name,
                                const control::ControlOptions& opts);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_TSE_IO_H_
