// `vsl microsim`'s experiment (tools/microsim_cmd.cc parses the command line and calls
// these): the config read into one LoopSetup, the --controller tokens expanded and checked
// against it, and the runs: one in this process, or the controller x seed fan-out over child
// processes of the binary (libsumo runs one simulation per process), --jobs at a time, each
// writing <stem>.<controller tag>.s<seed>.h5, then the summary file.
#ifndef VSL_SRC_CLOSED_LOOP_MICROSIM_EXPERIMENT_H_
#define VSL_SRC_CLOSED_LOOP_MICROSIM_EXPERIMENT_H_

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "src/closed_loop/microsim_config.h"
#include "src/closed_loop/microsim_loop.h"
#include "src/control/buffer_policy.h"
#include "src/control/controller.h"
#include "src/microsim/output.h"

namespace vsl::closed_loop {

// A microsim config read and checked: the run setup, [action], and the effective config
// (TOML) that every output records.
struct MicrosimExperiment {
  LoopSetup setup;
  MicrosimAction action;
  std::string config_toml;
  // [policy] path: the world's own policy (checkpoints/<config stem>/policy.pt in the
  // shipped configs), used by --controller policy when --policy is not given; "" = none.
  // policy_path_where is the key's "file:line" (or "--set") for the error that names it.
  std::string policy_path;
  std::string policy_path_where;
};

// Reads config_path with the --set overrides ([analysis] is `vsl analyze`'s and the
// guard's), checks every key used and the setup (LoopSetup::Validate); no_figures turns the
// figures off. vsl::InputError naming file, key and line.
MicrosimExperiment LoadMicrosimExperiment(const std::string& config_path,
                                          const std::vector<std::string>& sets, bool no_figures);

// The policy file of --controller policy: --policy when given (cli_path), else [policy]
// path. vsl::InputError when neither names one ("--policy is required"), or when [policy]
// path names no file (naming the key, its line and the working directory it is relative to).
std::string ResolveMicrosimPolicy(const MicrosimExperiment& e, const std::string& cli_path);

// --seeds "1,2,3": distinct integers in [0, 2^31), at least one; vsl::InputError otherwise.
std::vector<int64_t> ParseSeeds(const std::string& s);

// The output path without its ".h5" (the stem of run files and figures).
std::string OutputStem(const std::string& out);

// The --controller tokens in order, sweep expanded (sweep_points constants over [action],
// 7 when 0; constant:off too where the policy's range includes "off"), each constant
// checked against [action], none given twice; probe runs (av.probe_speeds_mps) take only
// none. vsl::InputError naming the token and config_path.
std::vector<control::ControllerSpec> ExpandMicrosimControllers(
    const std::vector<std::string>& tokens, const MicrosimExperiment& e, int sweep_points,
    const std::string& config_path);

// The `timing` and `safety` lines of one run (machine-readable key=value).
std::string FormatTimingLines(const std::string& controller, int64_t seed,
                              const microsim::RunMetrics& m, const microsim::RunCounts& k,
                              double wall_s);

// One run in this process: writes out_path (and the figures under stem when on), prints the
// metrics and timing lines and (unless quiet) the comparison table on out, the file names
// on err.
void RunOneMicrosim(const MicrosimExperiment& e, const control::ControllerSpec& c,
                    std::shared_ptr<control::BufferPolicy> learned, int64_t seed,
                    const std::string& out_path, bool quiet, FILE* out, FILE* err);

// What the child processes of a fan-out are given besides controller and seed.
struct FanOutRequest {
  std::string self;         // the vsl binary (SelfExecutable())
  std::string config_path;  // as given, with the --set overrides below
  std::vector<std::string> sets;
  std::string policy_path;  // for the controllers that need the policy
  bool no_figures = false;
  int jobs = 0;  // parallel runs; 0: one per core
};

// Every controller x seed as a child process (`vsl microsim ... --quiet`), then each run's
// metrics and timing lines on out (controller order, then seed order), the summary file
// out_path, the all_runs line and (unless quiet) the comparison table; progress and file
// names on err. std::runtime_error when a run fails, after printing its log.
void RunMicrosimFanOut(const MicrosimExperiment& e,
                       const std::vector<control::ControllerSpec>& controllers,
                       const std::vector<int64_t>& seeds, const FanOutRequest& request,
                       const std::string& out_path, bool quiet, FILE* out, FILE* err);

}  // namespace vsl::closed_loop

#endif  // VSL_SRC_CLOSED_LOOP_MICROSIM_EXPERIMENT_H_
