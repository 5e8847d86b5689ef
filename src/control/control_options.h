// Options of the control layer's target-speed pipeline (pipeline.h; paper, Figure "Data
// pipeline for the Speed Planner", steps 2-6) and their one TOML parser. The same tables,
// keys and parser serve the deployed planner (`vsl plan`, configs/planner*.toml), the RL
// environment (configs/default.toml) and the microsimulation (configs/microsim.toml), so a
// key means the same thing wherever the pipeline runs.
//
// Tables:
//   [planner]    corridor and input handling: start_m, end_m, grid_step_m, lanes,
//                lane_nums (the corridor keys; in an env config the corridor is the road
//                and these keys are errors), fusion_cell_m, fusion_window_s,
//                max_snapshot_age_s, max_speed_mps, max_gap_m, density_channel,
//                vehicle_length_m, lanes_per_profile, count_penetration
//   [smoothing]  design::KernelOptions: kernel, window_m, sigma_m
//   [fd]         design::GreenshieldsFd of the density estimate: gamma_mps,
//                rho_max_veh_per_m, or calibration_csv (+ calibration_fit) to fit it
//   [buffer]     design::DesignOptions (mode, queue threshold, a_d, l_max, floor, gap rule,
//                preventive-mode keys)
//   [bottleneck] where the buffer is designed: known_m (known recurrent bottlenecks),
//                identify, known_match_m, and design::FrontierOptions (the PeMS frontier
//                rule and the track classification of the identification)
//   [mpc]        MpcOptions of the optimal planner (controller "mpc")
//   [guard]      enabled: the guard of issue 26 (GuardOptions)
//   [zone_inputs] with planner.zone_inputs in a `vsl plan` / `vsl microsim` config: the
//                bottleneck zone whose capacity is estimated (zone_estimate.h), the keys of
//                [[road.zone]] (start_m, end_m, speed_limit_mps, dynamic = true and its
//                law); an env config's zone is its own [[road.zone]] and the table an error
#ifndef VSL_SRC_CONTROL_CONTROL_OPTIONS_H_
#define VSL_SRC_CONTROL_CONTROL_OPTIONS_H_

#include <optional>
#include <string>
#include <vector>

#include "src/control/mpc_planner.h"
#include "src/control/zone_estimate.h"
#include "src/design/bottleneck_identification.h"
#include "src/design/buffer_design.h"
#include "src/design/kernel_smoothing.h"
#include "src/io/config.h"

namespace vsl::control {

// [bottleneck] Where buffers are designed (beyond the frontier rule of `frontier`).
//   Known sites: a recurrent bottleneck (a weaving area, a lane drop) is where it is every
//   morning; its head x_bn is known from history. The pipeline designs a buffer at every
//   known site at every update, so the preventive buffer can act before breakdown.
//   Identified sites: with identify = true, every standing bottleneck the frontier tracker
//   classifies (design::BottleneckTracker) is a site too, except one within known_match_m
//   of a known site, which is that site (the tracker finds the congestion head, which sits
//   at or past the known head of the same bottleneck).
//   known_m = [] with identify = true is the paper's planner (a buffer only after a queue
//   is found); known_m = [x] with identify = false is a training oracle's fixed x_bn.
//   The frontier rule (PeMS, Chen et al. 2004) compares adjacent detector stations, 0.5 to
//   1 mile apart: its 20 mph differential is a jump over that spacing. The paper's fusion
//   gives each vehicle's mean speed over the fusion window to every cell it drove through,
//   so a vehicle that left a queue during the window spreads its intermediate mean over
//   the whole stretch: the fused profile rises over ~1 km at a queue head and no pair of
//   its knots reaches the differential (measured in the env and in SUMO). So the tracker
//   runs on the INRIX segment profile of the snapshot by default (identify_on =
//   "segments", the spacing the rule and the frontier predictor's labels are made for);
//   "fused" runs it on the fused profile (the earlier planner's choice), optionally
//   resampled every frontier_spacing_m (centres start_m + spacing/2 + k spacing; 0: the
//   profile's own knots).
enum class IdentifyOn { kSegments, kFused };
const char* IdentifyOnName(IdentifyOn i);  // "segments", "fused"
struct LocateOptions {
  std::vector<double> known_m;  // strictly increasing, finite
  bool identify = true;
  double known_match_m = 1500.0;  // >= 0
  IdentifyOn identify_on = IdentifyOn::kSegments;
  double frontier_spacing_m = 0.0;  // >= 0; 0: the knots of the profile identified on
  void Validate(const std::string& prefix = "bottleneck") const;  // vsl::KeyError
};

// [guard] (issue 26, "do no harm"): at each site the pipeline lays a buffer only where the
// bound of the site's calibrated parameters is positive (design::SiteGainBound, the function
// `vsl analyze` computes its bound with); elsewhere the site gets no buffer (design status
// guard_closed, target = the smoothed TSE), whatever the policy asks. The key is
// guard.enabled; its default is the caller's: on where the config opts into "off" ([action]
// off_band_veh_per_m > 0: the env, `vsl microsim`, `vsl analyze`), off otherwise (every
// config shipped before issue 26 plans as before, bit for bit; `vsl plan` configs set it).
// The site parameters are filled by the caller from the same builder `vsl analyze` uses
// (envs::EnvConfig::SiteInput, closed_loop::MicrosimSiteInput, design::SiteControllability
// with [analysis] dropped_discharge_veh_per_s for `vsl plan`); every site shares them, as
// every site shares the design's [buffer] parameters.
struct GuardOptions {
  bool enabled = false;
  design::ControllabilityInput site;  // demand, duration and table unused
};

struct ControlOptions {
  // Corridor [start_m, end_m] in the direction of travel (postmiles converted to m).
  double start_m = 0.0;
  double end_m = 15000.0;
  // Planner grid: start_m, start_m + step, ..., and end_m itself (the last interval is
  // shorter when the length is not a multiple of the step).
  double grid_step_m = 100.0;
  // Lane labels as the CIRCLES vehicle stack numbers them (lane_num in the plan, lane in
  // the pings). lanes in the config must equal lane_nums.size().
  std::vector<int> lane_nums = {1, 2, 3};
  // Fusion (paper, "Fusion Module"): sub-segment length and the ping window before `now`.
  double fusion_cell_m = 50.0;
  double fusion_window_s = 60.0;
  // Latest snapshot older than this (relative to now) is stale. 0 disables the check.
  double max_snapshot_age_s = 300.0;
  // Speeds above this (m/s) in the TSE or the pings are rejected as absurd.
  double max_speed_mps = 60.0;
  // The density channel (issue 27; fusion.h): pings may carry the AV's space gap to its
  // leader (m, bumper to bumper, its ACC radar). Gaps above max_gap_m are absurd (a radar
  // reads ~150-250 m; a vehicle without a leader in range reports none) and rejected.
  double max_gap_m = 300.0;
  // density_channel: the design density (and, for a policy that observes it, the density
  // row) is the density the gaps imply where AVs drove in the fusion window,
  // lanes_per_profile / (gap + vehicle_length_m) (one lane's spacing times the lanes one
  // profile aggregates: the env's lane-aggregate corridor has 4, a planner lane 1), and
  // the FD of the fused speed elsewhere. false (default): the FD everywhere, as before.
  bool density_channel = false;
  double vehicle_length_m = 5.0;
  double lanes_per_profile = 1.0;
  // The count channel (issue 27 item 1, needs density_channel): > 0 is the AVs' share of the
  // traffic, and where no gap was read the density of a segment the AVs pinged in is their
  // ping count scaled by it (fusion.h, Edie's density of the AVs over 1 / penetration). 0
  // (default): off, as before.
  double count_penetration = 0.0;
  // The zone inputs (issue 27 item 5, zone_estimate.h; planner.zone_inputs): each policy
  // row ends with the estimate of the day's zone capacity and the zone's fresh density.
  // Off (default): the rows and the plans as before.
  ZoneInputOptions zone_inputs;

  design::KernelOptions smoothing;
  design::DesignOptions design;  // design.fd is the FD of the density estimate
  design::FrontierOptions bottleneck;
  LocateOptions locate;
  MpcOptions mpc;
  GuardOptions guard;

  // Throws vsl::KeyError naming the key ("planner.grid_step_m", "buffer.decel_mps2") and
  // the value.
  void Validate() const;
  // The planner grid (see grid_step_m).
  std::vector<double> Grid() const;
  double length_m() const { return end_m - start_m; }
};

// Which [planner] keys a config may hold.
enum class CorridorKeys {
  kRequired,  // `vsl plan`, `vsl microsim`: [planner] with the corridor keys
  kForbidden  // the RL env: the corridor is the road; [planner] is optional and holds only
              // the input and fusion keys
};

// Reads the tables above from config into *o (missing keys keep o's values), validates and
// (kRequired, guard on) fills guard.site from the design and [analysis], and
// attaches file:line to any error (io::WithKeyLocations). Unknown keys inside these tables
// are left for the caller's Config::CheckAllKeysUsed(). A relative fd.calibration_csv is
// resolved against the directory of the config file. With kForbidden the caller sets the
// corridor (start_m, end_m, grid_step_m, lane_nums) and the FD defaults before the call;
// `validate` false skips Validate() (the env validates once it has filled in the rest).
void ParseControlOptions(const io::Config& config, CorridorKeys corridor, ControlOptions* o,
                         bool validate = true);
ControlOptions ParseControlOptions(const io::Config& config);  // kRequired, from defaults

// The keys of one table, for callers that read a table on its own (the microsim's
// [policy]-free tables, tests). Each keeps the values of keys that are absent.
void ParseDesignKeys(const io::ConfigTable& buffer, design::DesignOptions* d);
void ParseMpcKeys(const io::ConfigTable& mpc, MpcOptions* o);
void ParseFrontierKeys(const io::ConfigTable& bottleneck, design::FrontierOptions* f,
                       LocateOptions* locate);
void ParseKernelKeys(const io::ConfigTable& smoothing, design::KernelOptions* k);
void ParseGuardKeys(const io::ConfigTable& guard, GuardOptions* g);
// [analysis] dropped_discharge_veh_per_s (required, in (0, 1e3] and at most the design's
// metered capacity): the zone's calibrated discharge once broken down (`vsl calibrate`), read
// by `vsl analyze` and by the guard; vsl::InputError naming the key and its line otherwise.
double ParseDroppedDischarge(const io::Config& config, const design::DesignOptions& design);

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_CONTROL_OPTIONS_H_
