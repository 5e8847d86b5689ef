// Service mode of the planner (`vsl plan --watch DIR`): re-plans whenever a new TSE
// snapshot file appears in DIR, keeping the bottleneck history across updates.
//
// - DIR is polled every poll_s seconds. Candidate files: regular files named *.csv, not
//   starting with '.', not containing ".tmp" (producers should write elsewhere or under
//   a temporary name and rename into DIR, so a file is complete when it appears). Each
//   file is processed once, new files in (mtime, name) order; files already present at
//   start are processed first, in the same order, as the history they are.
// - A file's snapshots not later than the last update are dropped (logged); earlier
//   snapshots of the file feed the history (ControlPipeline::AddHistory) and the latest one
//   is planned on (ControlPipeline::Update) with the pings file, re-read at every update
//   when given (missing or invalid pings: logged, planned without fusion).
// - One log line per plan with the update latency (ms) and the total including I/O (with
//   the mpc controller also each lane's solve status, and one more line per lane that fell
//   back to the smoothed profile, saying why).
// - A bad snapshot file (any vsl::InputError: malformed, absurd, stale, ...) or a failed
//   write is logged and skipped; the last good plan stays on disk untouched (outputs are
//   atomic). Other exceptions propagate.
// - Stops when *stop becomes non-zero (set from a SIGINT/SIGTERM handler), after
//   max_plans successful plans (0: unlimited), or, with once, after one pass over DIR.
#ifndef VSL_SRC_PLANNER_SERVICE_H_
#define VSL_SRC_PLANNER_SERVICE_H_

#include <csignal>
#include <cstdio>
#include <optional>
#include <string>

#include "src/control/buffer_policy.h"
#include "src/control/pipeline.h"

namespace vsl::planner {

struct ServiceOptions {
  std::string watch_dir;
  std::string pings_path;   // empty: no fusion
  std::string out_json;     // speed_planner.json
  std::string out_profile;  // empty: none
  std::string config_toml;  // for the HDF5 profile's config attribute
  double poll_s = 0.5;
  long max_plans = 0;  // 0: unlimited
  bool once = false;
  std::optional<double> fixed_now;  // plan time for every update (tests); else wall clock
  // A policy with observation memory (issue 27): its memory is kept between updates, loaded
  // from this file at start and written after every plan (one_shot.h LoadPolicyMemory);
  // empty: kept in memory only. A gap longer than planner.max_snapshot_age_s between
  // updates reinitialises it, logged.
  std::string memory_state;
};

struct ServiceStats {
  long plans = 0;
  long skipped_files = 0;
};

// Runs until a stop condition (header). log receives one line per event.
// policy: the buffer policy the pipeline queries (null with the mpc controller).
ServiceStats RunPlannerService(control::ControlPipeline& pipeline, control::BufferPolicy* policy,
                               const ServiceOptions& opts, const volatile std::sig_atomic_t* stop,
                               std::FILE* log);

// Wall-clock Unix time in seconds.
double UnixNow();

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_SERVICE_H_
