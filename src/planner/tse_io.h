// Planner inputs (DESIGN.md section 8): INRIX-like segment speeds and vehicle pings, read
// from strict CSV (src/io/csv.h) and checked cell by cell. Every rejection is a
// vsl::InputError "<file>:<line>: row <r>, column '<name>': <what>" (exit 2).
#ifndef VSL_SRC_PLANNER_TSE_IO_H_
#define VSL_SRC_PLANNER_TSE_IO_H_

#include <cstddef>
#include <string>
#include <vector>

namespace vsl::planner {

struct PlannerOptions;

// One TSE update: segment centres x_j (strictly increasing, inside the corridor) and
// average segment speeds v_j (eq. E:inrix_seg), published at time_s (Unix s).
struct TseSnapshot {
  double time_s = 0.0;
  std::vector<double> position_m;
  std::vector<double> speed_mps;
  // Where the snapshot came from, for messages: "<file>:<line>: row <r>" of its first row.
  std::string source;
};

// One controlled-vehicle observation (paper, "Fusion Module"). lane is the lane label
// (PlannerOptions::lane_nums, the plan's lane_num).
struct Ping {
  std::string vehicle_id;
  double time_s = 0.0;
  double position_m = 0.0;
  int lane = 0;
  double speed_mps = 0.0;
};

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
TseReadResult ReadTseCsv(const std::string& path, const PlannerOptions& opts);
TseReadResult ParseTseCsv(const std::string& text, const std::string& source_name,
                          const PlannerOptions& opts);

// Reads `vehicle_id,time_s,position_m,lane,speed_mps`. vehicle_id non-empty; time and
// position finite; lane an integer; speed finite in [0, max_speed_mps]. A header without
// rows is valid (no pings). Corridor, lane and time-window filtering is the planner's job.
std::vector<Ping> ReadPingsCsv(const std::string& path, const PlannerOptions& opts);
std::vector<Ping> ParsePingsCsv(const std::string& text, const std::string& source_name,
                                const PlannerOptions& opts);

// Staleness: throws vsl::InputError naming snapshot.source, column time_s, the age and
// planner.max_snapshot_age_s when now - time_s > max_snapshot_age_s (0 disables).
void CheckFresh(const TseSnapshot& latest, double now, const PlannerOptions& opts);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_TSE_IO_H_
