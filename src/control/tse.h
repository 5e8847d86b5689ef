// The control layer's inputs (DESIGN.md section 8): one TSE snapshot of INRIX-like segment
// speeds and the controlled vehicles' pings. The deployed planner reads them from CSV
// (src/planner/tse_io.h); the RL environment and the microsimulation build them from their
// own simulated measurements, so that all three feed the same pipeline (pipeline.h).
#ifndef VSL_SRC_CONTROL_TSE_H_
#define VSL_SRC_CONTROL_TSE_H_

#include <limits>
#include <string>
#include <vector>

namespace vsl::control {

// One TSE update: segment centres x_j (strictly increasing) and average segment speeds v_j
// (paper, eq. E:inrix_seg), measured at time_s (Unix s in the field; episode s in the env).
struct TseSnapshot {
  double time_s = 0.0;
  std::vector<double> position_m;
  std::vector<double> speed_mps;
  // Where the snapshot came from, for messages: "<file>:<line>: row <r>" of its first row.
  std::string source;
};

// One controlled-vehicle observation (paper, "Fusion Module"). lane is the lane label
// (ControlOptions::lane_nums, the plan's lane_num).
struct Ping {
  std::string vehicle_id;
  double time_s = 0.0;
  double position_m = 0.0;
  int lane = 0;
  double speed_mps = 0.0;
  // Space gap to the leader (m, bumper to bumper, the AV's radar; issue 27's density
  // channel); NaN: not reported (older ping files, no leader in radar range).
  double gap_m = std::numeric_limits<double>::quiet_NaN();
};

// Staleness: throws vsl::InputError naming snapshot.source, column time_s, the age and
// planner.max_snapshot_age_s when now - time_s > max_snapshot_age_s (0 disables).
void CheckFresh(const TseSnapshot& latest, double now, double max_snapshot_age_s);

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_TSE_H_
